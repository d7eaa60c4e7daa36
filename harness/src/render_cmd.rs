//! `ptbench render`: projected tetrahedra with any method of the registry, with the
//! phases timed, what was skipped counted, and (with `--against`) the error against a
//! reference image.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::{Args, ValueEnum};
use fits::{Fit, Method, MethodKind, Precision, method_desc};
use renderers::pt::{
    Framebuffer, Interp, Order, PtOptions, PtStats, Shading, centroid_order, mpvo_order,
};

use crate::camera_args::CameraArgs;
use crate::mesh_cmd::MeshArgs;
use crate::options::{TableArgs, TfArgs, parse_enum};
use crate::render_device::{Device, DeviceArg, GpuFilterArg};

/// Visibility sort.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SortArg {
    /// By view depth of the centroid (fast, approximate).
    Centroid,
    /// Williams' MPVO through face adjacency (exact for convex acyclic meshes).
    Mpvo,
    /// MPVO plus boundary-face relations along every pixel ray (exact for any acyclic mesh,
    /// convex or not).
    Mpvonc,
}

/// The note for `--interp perspective` with a method that does not interpolate fragments
/// (`vertex-linear`: its colours are interpolated from the thick vertex, the image is the
/// same bit for bit); it was taken without a word, and recorded in the image's header.
pub fn interp_note(desc: &fits::MethodDesc, interp: InterpArg) -> Option<String> {
    (interp == InterpArg::Perspective && matches!(desc.kind, fits::MethodKind::VertexLinear)).then(
        || {
            format!(
                "note: {} does not use --interp perspective: it interpolates the thick vertex's \
                 colour to the silhouette, not (Sf, Sb, l) per fragment; the image is the same \
                 as with --interp screen",
                desc.name
            )
        },
    )
}

/// Fragment interpolation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum InterpArg {
    /// Screen-linear (Sf, Sb, l), as the 2002 hardware (exact for orthographic cameras).
    Screen,
    /// Perspective-correct entry/exit surfaces.
    Perspective,
}

/// Framebuffer precision.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum FramebufferArg {
    /// f32 per channel.
    F32,
    /// 16-bit float per channel: the fragment's colour and every blend result rounded.
    F16,
    /// 8 bits per channel: the fragment's colour and every blend result rounded.
    U8,
}

/// Options of `ptbench render`.
#[derive(Args, Clone, Debug)]
#[command(after_long_help = crate::camera_args::PIXEL_CONVENTION_HELP)]
pub struct RenderArgs {
    #[command(flatten)]
    /// The mesh.
    pub mesh: MeshArgs,
    #[command(flatten)]
    /// Transfer function.
    pub tf: TfArgs,
    /// Segment method per fragment (`ptbench list`), or `vertex-linear`.
    #[arg(long, default_value = "poly2")]
    pub method: String,
    /// Polynomial fit (poly* methods).
    #[arg(long, default_value = "slice", value_parser = parse_enum::<Fit>)]
    pub fit: Fit,
    /// Table precision (table methods).
    #[arg(long, default_value = "f32", value_parser = parse_enum::<Precision>)]
    pub precision: Precision,
    #[command(flatten)]
    /// Table options (`--l-max` defaults to the mesh's largest tetrahedron thickness).
    pub table: TableArgs,
    #[command(flatten)]
    /// Camera and image size.
    pub camera: CameraArgs,
    /// Visibility sort.
    #[arg(long, value_enum, default_value = "centroid")]
    pub sort: SortArg,
    /// Fragment interpolation.
    #[arg(long, value_enum, default_value = "screen")]
    pub interp: InterpArg,
    /// Framebuffer precision.
    #[arg(long, value_enum, default_value = "f32")]
    pub framebuffer: FramebufferArg,
    /// Composite front to back (the visibility order reversed, "under") and skip the
    /// fragments of pixels already opaque (α ≥ 1 − 2⁻²⁰: what they could add is below
    /// 2⁻²⁰ a channel); the default is back to front ("over"), the paper's and the GPU's.
    /// CPU renderer, f32 framebuffer.
    #[arg(long)]
    pub front_to_back: bool,
    /// Output image (OpenEXR, premultiplied RGBA + coverage).
    #[arg(long, default_value = "results/render.exr")]
    pub out: PathBuf,
    /// Also write a PNG over the background.
    #[arg(long)]
    pub png: Option<PathBuf>,
    /// Background colour of the PNG, linear R,G,B in [0, 1] (needs --png: without it, it was
    /// taken and ignored, as --csv and --strict without --against were). White by default,
    /// as `reference --png` and the PNGs of `run` and `sweep`, so that PNGs of one scene
    /// compare side by side.
    #[arg(long, allow_hyphen_values = true, default_value = crate::reference_cmd::PNG_BACKGROUND, requires = "png", value_parser = crate::reference_cmd::parse_rgb, value_name = "R,G,B")]
    pub background: [f32; 3],
    /// Reference image to compare with (e.g. from `ptbench reference`).
    #[arg(long)]
    pub against: Option<PathBuf>,
    /// With --against: print the metrics as a CSV header and row.
    #[arg(long, requires = "against")]
    pub csv: bool,
    /// With --against: refuse a reference of another mesh, TF or camera (before rendering)
    /// instead of warning.
    #[arg(long, requires = "against")]
    pub strict: bool,
    /// Time N frames (median) and the "speed of light" (same rasterisation, constant
    /// integrand).
    #[arg(long, value_name = "N", num_args = 0..=1, default_missing_value = "3",
          allow_negative_numbers = true, value_parser = crate::options::parse_frames)]
    pub timing: Option<usize>,
    /// Also render with the other sort and count the pixels that change by more than 1/255.
    #[arg(long)]
    pub compare_sorts: bool,
    /// Renderer: the CPU rasteriser, or the wgpu renderer on the first Vulkan adapter (on
    /// lavapipe its times are CPU-emulated, not GPU figures; --timing says so).
    #[arg(long, value_enum, default_value = "cpu")]
    pub device: DeviceArg,
    /// With --device gpu: filter stein, poly*, preint3d and partial tables in the shader with
    /// the CPU's weights, or by the sampler's hardware linear filtering (f32 tables need
    /// FLOAT32_FILTERABLE). With --device cpu, `hardware` emulates lavapipe's 8-bit
    /// hardware filtering of u8 poly*, preint3d and partial tables (weights rounded to
    /// 1/256, each lerp rounded to 8 bits); other tables are filtered as by `shader`.
    #[arg(long, value_enum, default_value = "shader")]
    pub gpu_filter: GpuFilterArg,
    #[command(flatten)]
    /// Memory budget.
    pub memory: crate::memory::MemoryArgs,
}

fn print_stats(st: &PtStats, order: &Order, wall: Duration) {
    crate::outln!(
        "tets {}: drawn {} (class 1 {}, class 2 {}, cut by the near plane {}{}), skipped: {} invisible under the TF, {} off-screen or behind the eye, {} degenerate projections",
        st.tets,
        st.drawn(),
        st.class1,
        st.class2,
        st.near_clipped,
        if st.far_cells > 0 {
            format!(
                ", reaching beyond 1e6 pixels of the image and drawn per pixel {}",
                st.far_cells
            )
        } else {
            String::new()
        },
        st.culled_invisible,
        st.culled_offscreen,
        st.degenerate
    );
    crate::outln!(
        "triangles {}, fragments {}; time: sort {:.1} ms, projection {:.1} ms, binning {:.1} ms, raster+integration {:.1} ms, frame {:.1} ms",
        st.triangles,
        st.fragments,
        order.time.as_secs_f64() * 1e3,
        st.project.as_secs_f64() * 1e3,
        st.bin.as_secs_f64() * 1e3,
        st.raster.as_secs_f64() * 1e3,
        wall.as_secs_f64() * 1e3
    );
    if order.cycles > 0 {
        crate::outln!("mpvo: {} visibility cycles broken", order.cycles);
    }
    if st.occluded_fragments + st.occluded_visits > 0 {
        crate::outln!(
            "front to back: skipped {} fragments of opaque pixels and {} triangle visits of tiles whose box was opaque",
            st.occluded_fragments,
            st.occluded_visits
        );
    }
}

/// Runs `ptbench render`.
pub fn run(a: &RenderArgs) -> anyhow::Result<()> {
    crate::outputs::check_render(a)?;
    if a.front_to_back {
        anyhow::ensure!(
            a.framebuffer == FramebufferArg::F32,
            "--front-to-back composites in f32 only; drop --framebuffer {} or --front-to-back \
             (the limited-precision framebuffers emulate the GPU's back-to-front blending)",
            format!("{:?}", a.framebuffer).to_lowercase()
        );
        anyhow::ensure!(
            a.device == DeviceArg::Cpu,
            "--front-to-back is the CPU renderer's; drop --device gpu or --front-to-back (the \
             GPU blends back to front)"
        );
    }
    // The method, table options and TF first: a typo is reported before a large mesh
    // loads or generates (seconds for trumpet-size).
    let desc = method_desc(&a.method)?;
    let mut spec = a.table.spec(a.fit, a.precision)?;
    let tf = a.tf.load()?;
    let mesh = a.mesh.load()?;
    let (s_lo, s_hi) = mesh.scalar_range();
    crate::options::check_f32_scalars(&a.mesh.mesh.to_string(), &mesh)?;
    if let Some(n) = crate::options::scalar_range_note(&tf, "the mesh's", s_lo, s_hi) {
        crate::errln!("{n}");
    }
    let cam = a.camera.camera(mesh.bounds())?;
    // What the image is of, in its header; an --against of something else is refused here
    // under --strict (warned about after rendering otherwise).
    let identity = crate::compare::identity(&mesh, &tf, &cam);
    if let (Some(r), true) = (&a.against, a.strict) {
        crate::compare::check_identity(&a.out, Some(identity.clone()), r, true)?;
    }
    // Open the device first, so that a machine without one learns it before any table build.
    let mut dev = Device::open(a.device, a.gpu_filter)?;
    crate::outln!("camera: {}", cam.describe());
    if let Some(n) = crate::options::unused_options_note(desc, &spec) {
        crate::errln!("{n}");
    }
    if let Some(n) = interp_note(desc, a.interp) {
        crate::errln!("{n}");
    }
    // The tables cover the mesh's thickest cell unless --l-max was chosen (then say so where
    // the mesh has thicker cells: an explicit value is kept, even the default's 1).
    match a.table.l_max {
        None => spec.l_max = mesh.max_thickness(),
        Some(l) => {
            let thickest = mesh.max_thickness();
            let note = "the mesh's thickest cell";
            if let Some(n) = crate::options::beyond_l_max_note(desc, l, thickest, note) {
                crate::errln!("{n}");
            }
        }
    }
    let budget = a.memory.budget()?;
    crate::memory::check(
        &format!("a {}x{} image", cam.width, cam.height),
        crate::memory::image_bytes(cam.width, cam.height),
        budget,
    )?;
    if desc.uses_tables() {
        crate::memory::check_table(&a.method, &spec, budget)?;
    }
    let t0 = Instant::now();
    let method = match desc.kind {
        MethodKind::VertexLinear => Method::build("analytic", &tf, &spec)?,
        _ => dev.build_method(&a.method, &tf, &spec)?,
    };
    let build = t0.elapsed();
    // `--gpu-filter hardware` on the CPU: the table methods' u8 lookups emulate the
    // sampler (each `with_hardware_filter_u8` leaves other precisions as they are).
    let method = if a.device == DeviceArg::Cpu && a.gpu_filter == GpuFilterArg::Hardware {
        let (m, emulated) = match method {
            Method::Poly(p) => {
                let p = p.with_hardware_filter_u8(true);
                let on = p.emulates_hardware_filter_u8();
                (Method::Poly(p), on)
            }
            Method::Preint3d(p) => {
                let p = p.with_hardware_filter_u8(true);
                let on = p.emulates_hardware_filter_u8();
                (Method::Preint3d(p), on)
            }
            Method::Partial(p) => {
                let p = p.with_hardware_filter_u8(true);
                let on = p.emulates_hardware_filter_u8();
                (Method::Partial(p), on)
            }
            m => (m, false),
        };
        if emulated {
            crate::outln!(
                "--gpu-filter hardware on the CPU: the u8 lookup emulates lavapipe's 8-bit hardware filtering"
            );
        } else if let Some(note) = cpu_hardware_filter_unused_note(desc.name, &m) {
            crate::outln!("{note}");
        }
        m
    } else {
        method
    };
    let label = crate::options::label(desc, &spec);
    crate::outln!(
        "{label}: tables built in {:.3} s ({} bytes); l_max {}",
        build.as_secs_f64(),
        method.memory_bytes(),
        spec.l_max
    );
    if let Some(note) = dev.build_note() {
        crate::outln!("{note}");
    }
    if let Some(note) = gpu_filter_note(a.gpu_filter, &method) {
        crate::outln!("{note}");
    }
    let shading = match desc.kind {
        MethodKind::VertexLinear => Shading::VertexLinear(&method),
        _ => Shading::Segment(&method),
    };
    let opts = PtOptions {
        interp: match a.interp {
            InterpArg::Screen => Interp::Screen,
            InterpArg::Perspective => Interp::Perspective,
        },
        framebuffer: match a.framebuffer {
            FramebufferArg::F32 => Framebuffer::F32,
            FramebufferArg::F16 => Framebuffer::F16,
            FramebufferArg::U8 => Framebuffer::U8,
        },
        front_to_back: a.front_to_back,
    };
    let sort = |s: SortArg| match s {
        SortArg::Centroid => centroid_order(&mesh, &cam),
        SortArg::Mpvo => mpvo_order(&mesh, &cam),
        SortArg::Mpvonc => renderers::pt::mpvonc_order(&mesh, &cam),
    };
    let order = sort(a.sort);
    let t1 = Instant::now();
    let (img, st) = dev.render(&mesh, &tf, &cam, &order, &shading, &opts)?;
    print_stats(&st, &order, t1.elapsed());
    if let Method::Adaptive(m) = &method {
        // Path counts of this one render (the method's counters also count any earlier use).
        let c = m.path_counts();
        let share = |n: u64, total: u64| 100.0 * n as f64 / total.max(1) as f64;
        let tets = st.paths.map(|n| n as u64);
        let (tt, ft) = (tets.iter().sum::<u64>(), c.iter().sum::<u64>());
        let parts: Vec<String> = fits::adaptive::PATHS
            .iter()
            .zip(tets.iter().zip(c))
            .map(|(p, (&t, f))| {
                format!(
                    "{p}: {t} tets ({:.1} %), {f} fragments ({:.1} %)",
                    share(t, tt),
                    share(f, ft)
                )
            })
            .collect();
        crate::outln!("adaptive, by path: {}", parts.join("; "));
    }
    if let Some(n) = a.timing {
        anyhow::ensure!(
            (1..=1000).contains(&n),
            "--timing {n}: give 1..=1000 frames"
        );
        // The median frame's time and its phases.
        let median = |dev: &mut Device, sh: &Shading| -> anyhow::Result<(f64, PtStats)> {
            let mut ts = Vec::with_capacity(n);
            for _ in 0..n {
                let t = Instant::now();
                let (_, st) = dev.render(&mesh, &tf, &cam, &order, sh, &opts)?;
                ts.push((t.elapsed().as_secs_f64(), st));
            }
            ts.sort_by(|a, b| a.0.total_cmp(&b.0));
            Ok(ts.swap_remove(n / 2))
        };
        let (m, _) = median(&mut dev, &shading)?;
        let note = dev.timing_note();
        let (sol, sol_st) = median(&mut dev, &Shading::Constant([0.01, 0.01, 0.01, 0.02]))?;
        crate::outln!(
            "timing over {n} frames (median): {label} {:.1} ms ({:.1} M fragments/s); speed of light (constant integrand) {:.1} ms; integration share {:.0} %",
            m * 1e3,
            st.fragments as f64 / m / 1e6,
            sol * 1e3,
            100.0 * (1.0 - sol / m).max(0.0)
        );
        let threads = rayon::current_num_threads() as f64;
        let pb = (sol_st.project + sol_st.bin).as_secs_f64();
        crate::outln!(
            "speed of light phases (median frame): projection+binning {:.1} ms ({:.0} ns per tet per core on {threads} threads), raster {:.1} ms ({:.1} M fragments/s)",
            pb * 1e3,
            pb * threads / st.tets.max(1) as f64 * 1e9,
            sol_st.raster.as_secs_f64() * 1e3,
            sol_st.fragments as f64 / sol_st.raster.as_secs_f64() / 1e6
        );
        // The frames above reuse one visibility order; a new camera sorts again first.
        let mut sorts: Vec<f64> = (0..n).map(|_| sort(a.sort).time.as_secs_f64()).collect();
        sorts.sort_by(f64::total_cmp);
        let s = sorts[n / 2];
        crate::outln!(
            "visibility sort ({}) median {:.1} ms: a frame with a new camera {:.1} ms ({:.2} fps)",
            clap::ValueEnum::to_possible_value(&a.sort)
                .map_or_else(String::new, |v| v.get_name().to_string()),
            s * 1e3,
            (m + s) * 1e3,
            1.0 / (m + s)
        );
        if let Some(note) = note {
            crate::outln!("{note}");
        }
    }
    if a.compare_sorts {
        let other = sort(if a.sort == SortArg::Centroid {
            SortArg::Mpvo
        } else {
            SortArg::Centroid
        });
        let (img2, _) = dev.render(&mesh, &tf, &cam, &other, &shading, &opts)?;
        let changed = renderers::image::pixels_differing(&img, &img2, 1.0 / 255.0);
        let (name, cycles) = match a.sort {
            SortArg::Centroid => ("mpvo", other.cycles),
            SortArg::Mpvo => ("mpvo", order.cycles),
            SortArg::Mpvonc => ("mpvonc", order.cycles),
        };
        crate::outln!(
            "centroid vs {name}: {changed} pixels differ by more than 1/255 ({name} cycles: {cycles})"
        );
    }
    if let Some(d) = a.out.parent() {
        std::fs::create_dir_all(d)
            .with_context(|| format!("{}: cannot create folder", d.display()))?;
    }
    let comment = format!(
        "ptbench render: method {label}, tf {}, sort {:?}, interp {:?}, framebuffer {:?}{}; camera {} | {identity}",
        tf.name,
        a.sort,
        a.interp,
        a.framebuffer,
        if a.front_to_back {
            ", front to back"
        } else {
            ""
        },
        cam.describe()
    );
    img.write_exr(&a.out, &comment)?;
    crate::outln!("wrote {}", a.out.display());
    // What the render did, skipped and cost, beside the image.
    let prov = crate::provenance::Provenance::capture();
    let record = serde_json::json!({
        "command": prov.command, "commit": prov.commit, "machine": prov.machine, "date": prov.date,
        "mesh": mesh.source(), "scalar": mesh.scalar_name(), "tf": tf.name, "method": label,
        "sort": format!("{:?}", a.sort), "interp": format!("{:?}", a.interp),
        "framebuffer": format!("{:?}", a.framebuffer), "front_to_back": a.front_to_back,
        "camera": cam.describe(), "device": dev.describe(),
        "l_max": spec.l_max, "table_build_s": build.as_secs_f64(), "table_bytes": method.memory_bytes(),
        "tets": st.tets, "drawn_class1": st.class1, "drawn_class2": st.class2, "drawn_near_clipped": st.near_clipped, "drawn_far_per_pixel": st.far_cells,
        "skipped_invisible": st.culled_invisible, "skipped_offscreen": st.culled_offscreen,
        "skipped_degenerate": st.degenerate, "triangles": st.triangles, "fragments": st.fragments,
        "skipped_occluded_fragments": st.occluded_fragments, "skipped_occluded_visits": st.occluded_visits,
        "sort_ms": order.time.as_secs_f64() * 1e3, "mpvo_cycles": order.cycles,
        "projection_ms": st.project.as_secs_f64() * 1e3, "binning_ms": st.bin.as_secs_f64() * 1e3,
        "raster_integration_ms": st.raster.as_secs_f64() * 1e3,
    });
    if !renderers::output::is_special(&a.out) {
        let side = a.out.with_extension("json");
        renderers::output::write_bytes(&side, serde_json::to_string_pretty(&record)?.as_bytes())?;
        crate::outln!("wrote {}", side.display());
    }
    if let Some(p) = &a.png {
        img.write_png(p, a.background)?;
        crate::outln!("wrote {}", p.display());
    }
    if let Some(r) = &a.against {
        if !a.strict {
            crate::compare::check_identity(&a.out, Some(identity.clone()), r, false)?;
        }
        let (m, diff) = crate::compare::compare_files(&a.out, r, None, a.memory.budget()?)?;
        if a.csv {
            crate::outln!("{}", renderers::image::ImageMetrics::CSV_HEADER);
            crate::outln!("{}", m.csv_row());
        } else {
            crate::outln!(
                "against {}: RMSE {:.4e} mean {:.4e} max {:.4e} p99 {:.4e} PSNR {:.2} dB over {} px; diff {}",
                r.display(),
                m.rmse,
                m.mean_abs,
                m.max_abs,
                m.p99_abs,
                m.psnr,
                m.covered_pixels,
                diff.display()
            );
        }
    }
    Ok(())
}

/// The note for `--gpu-filter hardware` on the CPU where it emulates nothing: it emulates the
/// 8-bit sampler filtering of u8 `poly*`, `preint3d` and `partial` tables only, and for any
/// other method or precision the image is the default's (it was taken silently). `None`
/// for `stein` read at the nearest texel, which [`gpu_filter_note`] speaks of.
pub fn cpu_hardware_filter_unused_note(name: &str, method: &Method) -> Option<String> {
    if gpu_filter_note(GpuFilterArg::Hardware, method).is_some() {
        return None;
    }
    Some(format!(
        "note: --gpu-filter hardware on the CPU emulates the 8-bit hardware filtering of u8 \
         poly*, preint3d and partial tables only; {name} here is filtered as by --gpu-filter \
         shader (the default's image): give --precision u8, or --device gpu"
    ))
}

/// What `--gpu-filter hardware` leaves as it is for `method`, if anything: `stein` read at
/// the nearest texel (`--stein-filter nearest`), which has nothing to filter.
pub fn gpu_filter_note(filter: GpuFilterArg, method: &Method) -> Option<String> {
    let nearest = matches!(method, Method::Stein(m) if m.filter() == fits::SteinFilter::Nearest);
    (filter == GpuFilterArg::Hardware && nearest).then(|| {
        "note: --gpu-filter hardware leaves stein --stein-filter nearest as it is: a nearest \
         read has nothing to filter (the GPU reads the texel, as the CPU does)"
            .to_string()
    })
}
