//! [`CameraArgs`]: the camera and image-size options that every rendering command flattens
//! (`ptbench reference`, `ptbench render`).

use anyhow::Context;
use glam::DVec3;
use renderers::camera::{Camera, Projection};
use renderers::mesh::Aabb;

/// The pixel convention, for `--help` of every command that renders.
pub const PIXEL_CONVENTION_HELP: &str = "\
Pixel convention: pixel (i, j) is column i, row j, row 0 at the top; its ray passes \
through the pixel CENTRE, at ((i+1/2)/W, (j+1/2)/H) of the image plane. With forward \
d = normalize(look - eye), right = normalize(d x up), up' = right x d: an orthographic \
ray starts at eye + ((i+1/2)/W - 1/2)*(H_world*W/H)*right + (1/2 - (j+1/2)/H)*H_world*up' \
and runs along d; a perspective ray leaves the eye through the same image-plane point at \
distance 1 from it, with half-height tan(fov/2). Each image records the exact camera \
(--eye/--look/--up/--ortho-height|--fov/--size) in its metadata.

Camera: --eye/--look/--up give it exactly; else --azimuth/--elevation/--distance orbit the \
mesh centre (up +z); else the default view frames the mesh (orthographic, azimuth -60, \
elevation 25, 5 % margin). Without --ortho-height or --fov the projection is orthographic \
with the framing height.";

/// How far the eye may be from the mesh centre, in bounding-sphere radii. Both renderers
/// place each point relative to the eye in f64, rounded by about 2^-53 of the eye's
/// distance: measured on `prototype:400` at 80x60 (orthographic, eye along (1,1,1)), PT
/// against the ray caster gave RMSE 2.35e-6 at 1e3 and at 1e8 radii, 1.0e-4 at 1e12, and
/// at 1e16 both images were empty ("400 degenerate projections"), silently. At 1e9 radii the
/// rounding is about 1.1e-7 radii, under 1 % of a pixel of the largest image (32768 pixels
/// across 2 radii: 6.1e-5 radii a pixel).
pub const MAX_EYE_DISTANCE_RADII: f64 = 1e9;

/// Camera and image size.
#[derive(clap::Args, Debug, Clone)]
pub struct CameraArgs {
    /// Image size in pixels, `WxH`.
    #[arg(long, default_value = "1280x960", value_parser = parse_size, value_name = "WxH")]
    pub size: (u32, u32),
    /// Eye position (exact camera; with --look and --up).
    #[arg(long, allow_hyphen_values = true, value_parser = parse_vec3, value_name = "X,Y,Z",
          conflicts_with_all = ["azimuth", "elevation", "distance"])]
    pub eye: Option<DVec3>,
    /// Point the camera looks at, also the centre of an orbit (default: the mesh centre).
    #[arg(long, allow_hyphen_values = true, value_parser = parse_vec3, value_name = "X,Y,Z")]
    pub look: Option<DVec3>,
    /// Up vector (default: +z).
    #[arg(long, allow_hyphen_values = true, value_parser = parse_vec3, value_name = "X,Y,Z")]
    pub up: Option<DVec3>,
    /// Orthographic projection spanning this many world units vertically.
    #[arg(
        long,
        allow_hyphen_values = true,
        value_name = "H",
        conflicts_with = "fov"
    )]
    pub ortho_height: Option<f64>,
    /// Perspective projection with this vertical field of view, degrees.
    #[arg(long, allow_hyphen_values = true, value_name = "DEG")]
    pub fov: Option<f64>,
    /// Orbit: azimuth about +z from +x, degrees (default -60).
    #[arg(long, allow_hyphen_values = true, value_name = "A")]
    pub azimuth: Option<f64>,
    /// Orbit: elevation above the xy plane, degrees (default 25).
    #[arg(long, allow_hyphen_values = true, value_name = "E")]
    pub elevation: Option<f64>,
    /// Orbit: distance from the mesh centre (default 3 × the bounding-sphere radius).
    #[arg(long, allow_hyphen_values = true, value_name = "D")]
    pub distance: Option<f64>,
}

impl Default for CameraArgs {
    fn default() -> Self {
        CameraArgs {
            size: (1280, 960),
            eye: None,
            look: None,
            up: None,
            ortho_height: None,
            fov: None,
            azimuth: None,
            elevation: None,
            distance: None,
        }
    }
}

/// Parses `WxH`.
pub fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let bad = || format!("'{s}' is not an image size; write WxH, e.g. 1280x960");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let w: u32 = w.trim().parse().map_err(|_| bad())?;
    let h: u32 = h.trim().parse().map_err(|_| bad())?;
    if w == 0 || h == 0 || w > 32768 || h > 32768 {
        return Err(format!("image size {w}x{h}: use 1..=32768 pixels per side"));
    }
    Ok((w, h))
}

/// Parses `X,Y,Z` (finite numbers).
pub fn parse_vec3(s: &str) -> Result<DVec3, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("'{s}' is not a point; write X,Y,Z, e.g. 0.1,-0.2,3"))?;
    if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
        return Err(format!(
            "'{s}' is not a point; write three finite numbers X,Y,Z"
        ));
    }
    Ok(DVec3::new(v[0], v[1], v[2]))
}

impl CameraArgs {
    /// The camera for a mesh with bounding box `bounds` (used for the defaults), refused
    /// where the eye is beyond [`MAX_EYE_DISTANCE_RADII`] of it.
    pub fn camera(&self, bounds: Aabb) -> anyhow::Result<Camera> {
        self.build(bounds, true)
    }

    /// [`Self::camera`] without the eye's distance check: for the checks of a sweep's
    /// cameras against a unit box before the meshes load.
    pub fn camera_at_any_distance(&self, bounds: Aabb) -> anyhow::Result<Camera> {
        self.build(bounds, false)
    }

    fn build(&self, bounds: Aabb, check_distance: bool) -> anyhow::Result<Camera> {
        let (w, h) = self.size;
        let (lo, hi) = (DVec3::from_array(bounds.min), DVec3::from_array(bounds.max));
        anyhow::ensure!(
            lo.is_finite() && hi.is_finite(),
            "the mesh has no points to frame"
        );
        let framing = Camera::framing(lo, hi, w, h).context("framing the mesh")?;
        let projection = match (self.ortho_height, self.fov) {
            (Some(height), _) => Projection::Orthographic { height },
            (None, Some(fov_deg)) => Projection::Perspective { fov_deg },
            (None, None) => framing.projection,
        };
        let centre = 0.5 * (lo + hi);
        let radius = 0.5 * (hi - lo).length().max(1e-300);
        // Before the camera is built: an eye at 1e200 also overflowed the view direction's
        // length, which was refused as "--up is parallel to the view direction".
        let too_far = |what: String, dist: f64| -> anyhow::Result<()> {
            anyhow::ensure!(
                !check_distance || dist <= MAX_EYE_DISTANCE_RADII * radius,
                "{what} puts the eye {} world units from the mesh centre, {} times its \
                 bounding radius {}: beyond {} radii, f64 rounding of the points relative to \
                 the eye loses the mesh (an empty or wrong image); move the eye closer (an \
                 orthographic view is the same from any distance along its direction)",
                sig3(dist),
                sig3(dist / radius),
                sig3(radius),
                crate::options::num(MAX_EYE_DISTANCE_RADII)
            );
            Ok(())
        };
        if let Some(eye) = self.eye {
            // Scaled, so that the length of a vector of huge components does not overflow.
            let v = eye - centre;
            let m = v.abs().max_element();
            let dist = if m > 0.0 { m * (v / m).length() } else { 0.0 };
            too_far(
                format!(
                    "--eye {},{},{}",
                    crate::options::num(eye.x),
                    crate::options::num(eye.y),
                    crate::options::num(eye.z)
                ),
                dist,
            )?;
        }
        if let Some(dist) = self.distance.filter(|d| d.is_finite()) {
            too_far(
                format!("--distance {}", crate::options::num(dist)),
                dist.abs(),
            )?;
        }
        let cam = if let Some(eye) = self.eye {
            Camera::look_at(
                eye,
                self.look.unwrap_or(centre),
                self.up.unwrap_or(DVec3::Z),
                projection,
                w,
                h,
            )?
        } else if self.azimuth.is_some()
            || self.elevation.is_some()
            || self.distance.is_some()
            || self.look.is_some()
            || self.up.is_some()
            || self.ortho_height.is_some()
            || self.fov.is_some()
        {
            anyhow::ensure!(
                self.up.is_none(),
                "--up goes with --eye (an orbit camera's up is +z)"
            );
            Camera::orbit(
                self.look.unwrap_or(centre),
                self.azimuth.unwrap_or(-60.0),
                self.elevation.unwrap_or(25.0),
                self.distance.unwrap_or(3.0 * radius),
                projection,
                w,
                h,
            )?
        } else {
            framing
        };
        Ok(cam)
    }
}

/// `x` with three significant digits, in exponent form (`1.73e16`).
fn sig3(x: f64) -> String {
    format!("{x:.2e}")
}
