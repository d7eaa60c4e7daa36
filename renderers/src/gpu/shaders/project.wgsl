// Projection, culling and classification of the tetrahedra in visibility order (SPEC §3),
// one invocation per position of the order; CPU twin: `renderers::pt::cull_and_classify`
// and `renderers::pt::classify` (f64 there, f32 here, positions relative to the eye).
// Invocation k writes the 4 fan triangles of tetrahedron order[k] to vertices 12k…12k+11
// (unused triangles degenerate: zero area, no fragments), so the vertex buffer is in
// visibility order without a prefix sum. A tetrahedron cut by the near plane (the eye
// plane; CPU twin `renderers::pt::near::near_cell`) gets instead a quad over its pixel box
// in slots 0 and 1 whose vertices carry its index (`cell`), for the fragment shader to
// intersect each pixel's ray with it (`pt.wgsl`).

// Must be kept in sync with `ProjectParams` in `renderers/src/gpu/fans.rs`.
struct Params {
    forward: vec4<f32>,
    right: vec4<f32>,
    up: vec4<f32>,
    width: f32,
    height: f32,
    // Orthographic: image height in world units; perspective: tan(fov/2).
    half: f32,
    perspective: u32,
    n: u32,
    n_knots: u32,
    // 0: [sf, sb, l, 0]; 1: [1/zf, sf/zf, 1/zb, sb/zb].
    attr_mode: u32,
    pad: u32,
};

// Must be kept in sync with `Cell` in `renderers/src/gpu/analytic.rs`.
struct Cell {
    s0: f32,
    rho0: f32,
    drho: f32,
    pad: f32,
    k0: vec4<f32>,
    dk: vec4<f32>,
};

@group(0) @binding(0) var<uniform> P: Params;
// xyz: position minus the eye; w: scalar.
@group(0) @binding(1) var<storage, read> points: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> tets: array<vec4<u32>>;
@group(0) @binding(3) var<storage, read> order: array<u32>;
@group(0) @binding(4) var<storage, read> knots: array<f32>;
@group(0) @binding(5) var<storage, read> cells: array<Cell>;
// The vertex buffer, as words (7 per vertex: the layout of `GpuVertex` in
// `renderers/src/gpu/fans.rs`: pos.xy, attr.xyzw as f32 bits, then the cell).
@group(0) @binding(6) var<storage, read_write> verts: array<u32>;
// Counts: invisible, off-screen, class 1, class 2, degenerate, triangles, cut by the near
// plane.
@group(0) @binding(7) var<storage, read_write> counts: array<atomic<u32>, 8>;

// Relative size below which a projected area counts as zero (the CPU's AREA_EPS is 1e-12
// in f64; f32 cross products of a projection carry ~1e-7 of its squared extent).
const AREA_EPS: f32 = 1e-6;
// Coordinates beyond this many pixels are not drawn (the CPU's MAX_COORD).
const MAX_COORD: f32 = 1e6;
// Words per vertex (`GpuVertex`).
const VW: u32 = 7u;
// `GpuVertex::cell` of a fan triangle (`fans::NO_CELL`).
const NO_CELL: u32 = 0xffffffffu;
// A near-plane cell's pixel box is computed in f32 and widened by this many pixels on each
// side, so that it holds every pixel of the CPU's f64 box (the fragment shader discards
// the pixels whose rays miss the cell, so a wider box changes no image).
const NEAR_BOX_MARGIN: f32 = 1.0;
// Stand-in for an unbounded box side (kept finite for the shader).
const FAR: f32 = 1e30;

struct FanV {
    x: f32,
    y: f32,
    sf: f32,
    sb: f32,
    l: f32,
    zf: f32,
    zb: f32,
};

fn count_knots(s: f32, le: bool) -> u32 {
    var lo = 0u;
    var hi = P.n_knots;
    while lo < hi {
        let mid = (lo + hi) / 2u;
        let k = knots[mid];
        if (le && k <= s) || (!le && k < s) {
            lo = mid + 1u;
        } else {
            hi = mid;
        }
    }
    return lo;
}

fn rho_at(i: u32, s: f32) -> f32 {
    let c = cells[i];
    return max(c.rho0 + c.drho * (s - c.s0), 0.0);
}

// renderers::pt::invisible: zero extinction over [lo, hi] (right-continuous ends, both
// sides of every knot inside).
fn invisible(lo: f32, hi: f32) -> bool {
    if rho_at(count_knots(lo, true), lo) > 0.0 || rho_at(count_knots(hi, true), hi) > 0.0 {
        return false;
    }
    let start = count_knots(lo, true);
    let end = count_knots(hi, false);
    var a = lo;
    for (var i = start; i < end; i = i + 1u) {
        let k = knots[i];
        if rho_at(i, a) > 0.0 || rho_at(i, k) > 0.0 {
            return false;
        }
        a = k;
    }
    return true;
}

fn cross2(a: vec2<f32>, b: vec2<f32>, c: vec2<f32>) -> f32 {
    return (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
}

// The ray through continuous pixel position (x, y), relative to the eye.
fn ray_origin(x: f32, y: f32) -> vec3<f32> {
    if P.perspective != 0u {
        return vec3<f32>(0.0);
    }
    let u = (x / P.width - 0.5) * P.half * (P.width / P.height);
    let v = (0.5 - y / P.height) * P.half;
    return u * P.right.xyz + v * P.up.xyz;
}

fn ray_dir(x: f32, y: f32) -> vec3<f32> {
    if P.perspective == 0u {
        return P.forward.xyz;
    }
    let u = (x / P.width - 0.5) * 2.0 * P.half * (P.width / P.height);
    let v = (0.5 - y / P.height) * 2.0 * P.half;
    return normalize(P.forward.xyz + u * P.right.xyz + v * P.up.xyz);
}

fn face_scalar(a: vec3<f32>, b: vec3<f32>, c: vec3<f32>, sa: f32, sb: f32, sc: f32, x: vec3<f32>) -> f32 {
    let n = cross(b - a, c - a);
    let nn = dot(n, n);
    if nn <= 0.0 {
        return (sa + sb + sc) / 3.0;
    }
    let wa = max(dot(cross(c - b, x - b), n) / nn, 0.0);
    let wb = max(dot(cross(a - c, x - c), n) / nn, 0.0);
    let wc = max(1.0 - dot(cross(c - b, x - b), n) / nn - dot(cross(a - c, x - c), n) / nn, 0.0);
    return (wa * sa + wb * sb + wc * sc) / (wa + wb + wc);
}

// u in [0, 1] along a→b of the point closest to the ray o + t·d (unit d).
fn closest_u(o: vec3<f32>, d: vec3<f32>, a: vec3<f32>, b: vec3<f32>) -> f32 {
    let e = b - a;
    let w = a - o;
    let ee = dot(e, e);
    let ed = dot(e, d);
    let den = ee - ed * ed;
    if den > 1e-30 {
        return clamp((ed * dot(w, d) - dot(w, e)) / den, 0.0, 1.0);
    }
    return 0.0;
}

fn emit(base: u32, v: FanV) {
    var attr: vec4<f32>;
    if P.attr_mode == 1u {
        attr = vec4<f32>(1.0 / v.zf, v.sf / v.zf, 1.0 / v.zb, v.sb / v.zb);
    } else {
        attr = vec4<f32>(v.sf, v.sb, v.l, 0.0);
    }
    put(base, 2.0 * v.x / P.width - 1.0, 1.0 - 2.0 * v.y / P.height, attr, NO_CELL);
}

fn put(base: u32, x: f32, y: f32, attr: vec4<f32>, cell: u32) {
    let o = base * VW;
    verts[o] = bitcast<u32>(x);
    verts[o + 1u] = bitcast<u32>(y);
    verts[o + 2u] = bitcast<u32>(attr.x);
    verts[o + 3u] = bitcast<u32>(attr.y);
    verts[o + 4u] = bitcast<u32>(attr.z);
    verts[o + 5u] = bitcast<u32>(attr.w);
    verts[o + 6u] = cell;
}

fn clear_tri(base: u32) {
    for (var k = 0u; k < 3u * VW; k = k + 1u) {
        verts[base * VW + k] = 0u;
    }
}

// renderers::gpu::fans::box_quad: the two triangles over [b.x, b.z] × [b.y, b.w]
// (continuous pixel coordinates) in slots 0 and 1 of invocation k, carrying `cell`.
fn box_quad(k: u32, b: vec4<f32>, cell: u32) {
    let x0 = 2.0 * b.x / P.width - 1.0;
    let x1 = 2.0 * b.z / P.width - 1.0;
    let y0 = 1.0 - 2.0 * b.y / P.height;
    let y1 = 1.0 - 2.0 * b.w / P.height;
    let z = vec4<f32>(0.0);
    let base = k * 12u;
    put(base, x0, y0, z, cell);
    put(base + 1u, x1, y0, z, cell);
    put(base + 2u, x1, y1, z, cell);
    put(base + 3u, x0, y0, z, cell);
    put(base + 4u, x1, y1, z, cell);
    put(base + 5u, x0, y1, z, cell);
    clear_tri(base + 6u);
    clear_tri(base + 9u);
}

// Continuous pixel position of q (relative to the eye; in perspective q is in front).
fn project_point(q: vec3<f32>) -> vec2<f32> {
    let depth = dot(q, P.forward.xyz);
    var u: f32;
    var v: f32;
    if P.perspective != 0u {
        let t2 = 2.0 * P.half;
        u = dot(q, P.right.xyz) / (depth * t2 * P.width / P.height);
        v = dot(q, P.up.xyz) / (depth * t2);
    } else {
        u = dot(q, P.right.xyz) / (P.half * P.width / P.height);
        v = dot(q, P.up.xyz) / P.half;
    }
    return clamp(vec2<f32>((u + 0.5) * P.width, (0.5 - v) * P.height), vec2<f32>(-FAR), vec2<f32>(FAR));
}

// renderers::pt::near::near_cell for a tetrahedron that the near plane cuts: the box of
// the projection of its part in front, as inclusive pixel indices clamped to the image
// (x0 > x1 where it misses the image). In perspective the CPU bounds that part by a plane
// 1e-12 of the cell's depth range in front of the eye, beyond which f32 cannot resolve:
// here a point where an edge crosses the eye plane stands for the points just in front of
// it, which project towards infinity along its offset from the eye, so the box is
// unbounded on that side (both sides of an axis where the offset is zero).
fn near_box(p: array<vec3<f32>, 4>, z: array<f32, 4>) -> vec4<f32> {
    var b = vec4<f32>(FAR, FAR, -FAR, -FAR);
    var behind: array<bool, 4>;
    for (var i = 0u; i < 4u; i = i + 1u) {
        behind[i] = select(z[i] < 0.0, z[i] <= 0.0, P.perspective != 0u);
        if !behind[i] {
            let x = project_point(p[i]);
            b = vec4<f32>(min(b.xy, x), max(b.zw, x));
        }
    }
    for (var i = 0u; i < 4u; i = i + 1u) {
        for (var j = i + 1u; j < 4u; j = j + 1u) {
            if behind[i] == behind[j] {
                continue;
            }
            let q = p[i] + (p[j] - p[i]) * (z[i] / (z[i] - z[j]));
            if P.perspective == 0u {
                let x = project_point(q);
                b = vec4<f32>(min(b.xy, x), max(b.zw, x));
            } else {
                let r = dot(q, P.right.xyz);
                let u = dot(q, P.up.xyz);
                // x grows with the offset along `right`, y with the one against `up`.
                if r >= 0.0 { b.z = FAR; }
                if r <= 0.0 { b.x = -FAR; }
                if u >= 0.0 { b.y = -FAR; }
                if u <= 0.0 { b.w = FAR; }
            }
        }
    }
    let lo = max(ceil(b.xy - 0.5), vec2<f32>(0.0));
    let hi = min(floor(b.zw - 0.5), vec2<f32>(P.width - 1.0, P.height - 1.0));
    return vec4<f32>(lo, hi);
}

// Culls invocation k's tetrahedron: its four triangle slots cleared, counted as `code`
// (0 invisible under the TF, 1 off-screen or behind the eye).
fn cull(k: u32, code: u32) {
    atomicAdd(&counts[code], 1u);
    for (var j = 0u; j < 4u; j = j + 1u) {
        clear_tri(k * 12u + j * 3u);
    }
}

// Draws invocation k's tetrahedron per pixel: the quad over near_box(p, z) widened by
// NEAR_BOX_MARGIN, counted as `code` (6 cut by the near plane, 7 beyond MAX_COORD); culled
// as off-screen where the box misses the image (NaN-safe: a NaN box draws nothing).
fn near_quad(k: u32, p: array<vec3<f32>, 4>, z: array<f32, 4>, code: u32) {
    let b = near_box(p, z);
    if !(b.x <= b.z && b.y <= b.w) {
        cull(k, 1u);
        return;
    }
    let m = NEAR_BOX_MARGIN;
    let q = vec4<f32>(
        max(b.x - m, 0.0),
        max(b.y - m, 0.0),
        min(b.z + 1.0 + m, P.width),
        min(b.w + 1.0 + m, P.height)
    );
    box_quad(k, q, order[k]);
    atomicAdd(&counts[code], 1u);
}

// Writes triangle slot `slot` of invocation `k` (degenerate where the CPU's snap_tri would
// refuse it for its coordinates; zero-area triangles draw nothing by themselves).
fn tri(k: u32, slot: u32, a: FanV, b: FanV, c: FanV) -> u32 {
    let base = k * 12u + slot * 3u;
    let big = max(max(abs(a.x), abs(b.x)), max(max(abs(c.x), abs(a.y)), max(abs(b.y), abs(c.y))));
    let x0 = min(min(a.x, b.x), c.x);
    let x1 = max(max(a.x, b.x), c.x);
    let y0 = min(min(a.y, b.y), c.y);
    let y1 = max(max(a.y, b.y), c.y);
    // Zero area after snapping to 1/256 pixel, as the CPU's snap_tri decides (exact in
    // i32 while the edge vectors are below 181 pixels, the f32 area beyond: a larger
    // triangle has zero snapped area only when exactly collinear).
    let ai = vec2<i32>(round(vec2<f32>(a.x, a.y) * 256.0));
    let bi = vec2<i32>(round(vec2<f32>(b.x, b.y) * 256.0));
    let ci = vec2<i32>(round(vec2<f32>(c.x, c.y) * 256.0));
    let e1 = bi - ai;
    let e2 = ci - ai;
    var area: f32;
    if max(max(abs(e1.x), abs(e1.y)), max(abs(e2.x), abs(e2.y))) < 46340 {
        area = f32(e1.x * e2.y - e1.y * e2.x);
    } else {
        area = cross2(vec2<f32>(a.x, a.y), vec2<f32>(b.x, b.y), vec2<f32>(c.x, c.y));
    }
    let off = ceil(x1 - 0.5) < 0.0 || ceil(y1 - 0.5) < 0.0 || floor(x0 - 0.5) > P.width - 1.0
        || floor(y0 - 0.5) > P.height - 1.0;
    if !(big < MAX_COORD) || off || area == 0.0 {
        clear_tri(base);
        return 0u;
    }
    emit(base, a);
    emit(base + 1u, b);
    emit(base + 2u, c);
    return 1u;
}

@compute @workgroup_size(64)
fn cs_main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let k = gid.x + gid.y * 65535u * 64u;
    if k >= P.n {
        return;
    }
    let t = tets[order[k]];
    var p: array<vec3<f32>, 4>;
    var s: array<f32, 4>;
    for (var i = 0u; i < 4u; i = i + 1u) {
        let v = points[t[i]];
        p[i] = v.xyz;
        s[i] = v.w;
    }
    let lo = min(min(s[0], s[1]), min(s[2], s[3]));
    let hi = max(max(s[0], s[1]), max(s[2], s[3]));
    var drawn = 0u;
    // The near plane first, in the CPU's order (near_cell, then the TF for a cut cell).
    var zn: array<f32, 4>;
    for (var i = 0u; i < 4u; i = i + 1u) {
        zn[i] = dot(p[i], P.forward.xyz);
    }
    let dmin = min(min(zn[0], zn[1]), min(zn[2], zn[3]));
    let dmax = max(max(zn[0], zn[1]), max(zn[2], zn[3]));
    let front = select(dmin >= 0.0, dmin > 0.0, P.perspective != 0u);
    if !front {
        let e1 = p[1] - p[0];
        let e2 = p[2] - p[0];
        let e3 = p[3] - p[0];
        let det = dot(e1, cross(e2, e3));
        // Wholly behind, or of zero volume (nothing a ray could cross): as off-screen.
        if dmax <= 0.0 || det == 0.0 {
            cull(k, 1u);
            return;
        }
        if invisible(lo, hi) {
            cull(k, 0u);
            return;
        }
        near_quad(k, p, zn, 6u);
        return;
    }
    if invisible(lo, hi) {
        cull(k, 0u);
        return;
    }
    // Project: continuous pixel position and view depth.
    var q: array<vec2<f32>, 4>;
    var z: array<f32, 4>;
    var behind = false;
    for (var i = 0u; i < 4u; i = i + 1u) {
        let depth = dot(p[i], P.forward.xyz);
        var u: f32;
        var v: f32;
        if P.perspective != 0u {
            if depth <= 0.0 {
                behind = true;
            }
            let t2 = 2.0 * P.half;
            u = dot(p[i], P.right.xyz) / (depth * t2 * P.width / P.height);
            v = dot(p[i], P.up.xyz) / (depth * t2);
        } else {
            u = dot(p[i], P.right.xyz) / (P.half * P.width / P.height);
            v = dot(p[i], P.up.xyz) / P.half;
        }
        q[i] = vec2<f32>((u + 0.5) * P.width, (0.5 - v) * P.height);
        z[i] = depth;
    }
    // A vertex beyond MAX_COORD (extreme zooms, vertices just in front of the eye; NaN
    // too): the fan's triangles would be dropped, so per pixel as a near-plane cell, as
    // the CPU renderer draws it (PtStats::far_cells: counts[7]).
    var far = false;
    for (var i = 0u; i < 4u; i = i + 1u) {
        far = far || !(max(abs(q[i].x), abs(q[i].y)) < MAX_COORD);
    }
    if far {
        near_quad(k, p, zn, 7u);
        return;
    }
    let bx0 = min(min(q[0].x, q[1].x), min(q[2].x, q[3].x));
    let bx1 = max(max(q[0].x, q[1].x), max(q[2].x, q[3].x));
    let by0 = min(min(q[0].y, q[1].y), min(q[2].y, q[3].y));
    let by1 = max(max(q[0].y, q[1].y), max(q[2].y, q[3].y));
    if behind || bx1 < 0.0 || by1 < 0.0 || bx0 > P.width || by0 > P.height {
        cull(k, 1u);
        return;
    }
    var sil: array<FanV, 4>;
    for (var i = 0u; i < 4u; i = i + 1u) {
        sil[i] = FanV(q[i].x, q[i].y, s[i], s[i], 0.0, z[i], z[i]);
    }
    let ext = max((bx1 - bx0) * (bx1 - bx0) + (by1 - by0) * (by1 - by0), 1e-30);
    // Class 1: vertex kk inside (or on) the triangle of the other three.
    var others = array<vec3<u32>, 4>(vec3<u32>(1u, 2u, 3u), vec3<u32>(0u, 2u, 3u), vec3<u32>(0u, 1u, 3u), vec3<u32>(0u, 1u, 2u));
    for (var kk = 0u; kk < 4u; kk = kk + 1u) {
        let a = others[kk].x;
        let b = others[kk].y;
        let c = others[kk].z;
        let area = cross2(q[a], q[b], q[c]);
        if abs(area) <= AREA_EPS * ext {
            continue;
        }
        let sg = sign(area);
        let w0 = cross2(q[b], q[c], q[kk]) * sg;
        let w1 = cross2(q[c], q[a], q[kk]) * sg;
        let w2 = cross2(q[a], q[b], q[kk]) * sg;
        if w0 >= 0.0 && w1 >= 0.0 && w2 >= 0.0 {
            let o = ray_origin(q[kk].x, q[kk].y);
            let d = ray_dir(q[kk].x, q[kk].y);
            let n = cross(p[b] - p[a], p[c] - p[a]);
            let den = dot(d, n);
            var thick = sil[kk];
            if abs(den) > 0.0 {
                let tk = dot(p[kk] - o, d);
                let tq = dot(p[a] - o, n) / den;
                let qpt = o + tq * d;
                let sq = face_scalar(p[a], p[b], p[c], s[a], s[b], s[c], qpt);
                let zq = dot(qpt, P.forward.xyz);
                let l = abs(tq - tk);
                if tk <= tq {
                    thick = FanV(q[kk].x, q[kk].y, s[kk], sq, l, z[kk], zq);
                } else {
                    thick = FanV(q[kk].x, q[kk].y, sq, s[kk], l, zq, z[kk]);
                }
            }
            drawn += tri(k, 0u, thick, sil[a], sil[b]);
            drawn += tri(k, 1u, thick, sil[b], sil[c]);
            drawn += tri(k, 2u, thick, sil[c], sil[a]);
            clear_tri(k * 12u + 9u);
            atomicAdd(&counts[2], 1u);
            atomicAdd(&counts[5], drawn);
            return;
        }
    }
    // Class 2: the crossing pair among (01,23), (02,13), (03,12).
    var pairs = array<vec4<u32>, 3>(vec4<u32>(0u, 1u, 2u, 3u), vec4<u32>(0u, 2u, 1u, 3u), vec4<u32>(0u, 3u, 1u, 2u));
    for (var pi = 0u; pi < 3u; pi = pi + 1u) {
        let i = pairs[pi].x;
        let j = pairs[pi].y;
        let kk = pairs[pi].z;
        let m = pairs[pi].w;
        let d1 = cross2(q[i], q[j], q[kk]);
        let d2 = cross2(q[i], q[j], q[m]);
        let d3 = cross2(q[kk], q[m], q[i]);
        let d4 = cross2(q[kk], q[m], q[j]);
        if d1 * d2 < 0.0 && d3 * d4 < 0.0 {
            let tt = d3 / (d3 - d4);
            let x = q[i] + tt * (q[j] - q[i]);
            let o = ray_origin(x.x, x.y);
            let d = ray_dir(x.x, x.y);
            let ua = closest_u(o, d, p[i], p[j]);
            let ub = closest_u(o, d, p[kk], p[m]);
            let pa = p[i] + ua * (p[j] - p[i]);
            let pb = p[kk] + ub * (p[m] - p[kk]);
            let sa = s[i] + ua * (s[j] - s[i]);
            let sb = s[kk] + ub * (s[m] - s[kk]);
            let da = dot(pa - o, d);
            let db = dot(pb - o, d);
            let za = dot(pa, P.forward.xyz);
            let zb = dot(pb, P.forward.xyz);
            let l = abs(db - da);
            var thick: FanV;
            if da <= db {
                thick = FanV(x.x, x.y, sa, sb, l, za, zb);
            } else {
                thick = FanV(x.x, x.y, sb, sa, l, zb, za);
            }
            drawn += tri(k, 0u, thick, sil[i], sil[kk]);
            drawn += tri(k, 1u, thick, sil[kk], sil[j]);
            drawn += tri(k, 2u, thick, sil[j], sil[m]);
            drawn += tri(k, 3u, thick, sil[m], sil[i]);
            atomicAdd(&counts[3], 1u);
            atomicAdd(&counts[5], drawn);
            return;
        }
    }
    atomicAdd(&counts[4], 1u);
    for (var j = 0u; j < 4u; j = j + 1u) {
        clear_tri(k * 12u + j * 3u);
    }
}
