//! Cameras (SPEC §3–4, issue 4): orthographic and perspective, given exactly by eye, look
//! and up, or by orbit parameters around a target.
//!
//! Conventions (the same as `../shared/golden/README.md`): forward `d = normalize(look −
//! eye)`, `right = normalize(d × up)`, `up' = right × d`. Pixel `(i, j)` — column `i`, row
//! `j`, row 0 at the top — has its centre at `((i+½)/W, (j+½)/H)` of the image plane. For
//! an orthographic camera of image height `h` (world units) the centre lies
//! `((i+½)/W − ½)·(h·W/H)` along `right` and `(½ − (j+½)/H)·h` along `up'` from the eye,
//! and its ray runs along `d`; for a perspective camera of vertical field of view `fov` the
//! ray leaves the eye through the same image-plane point at distance 1 with half-height
//! `tan(fov/2)`.

use glam::DVec3;

/// Projection of a camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Projection {
    /// Parallel rays; the image spans this many world units vertically.
    Orthographic {
        /// Image height in world units.
        height: f64,
    },
    /// Rays from the eye; vertical field of view in degrees.
    Perspective {
        /// Vertical field of view, degrees.
        fov_deg: f64,
    },
}

/// A camera and an image size.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Eye position.
    pub eye: DVec3,
    /// Unit forward direction.
    pub forward: DVec3,
    /// Unit right direction.
    pub right: DVec3,
    /// Unit up direction (orthogonal to forward and right).
    pub up: DVec3,
    /// The point looked at, as given (`forward` is its normalised direction from `eye`).
    pub look: DVec3,
    /// The up vector as given (`up` is its orthonormalised form); with `eye` and `look`
    /// it reproduces the camera bit for bit ([`Camera::describe`]).
    pub up_given: DVec3,
    /// Projection.
    pub projection: Projection,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
}

/// A ray: origin and unit direction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Origin.
    pub origin: DVec3,
    /// Unit direction.
    pub dir: DVec3,
}

/// Why a camera is not usable.
#[derive(thiserror::Error, Debug, PartialEq)]
#[non_exhaustive]
pub enum CameraError {
    /// Eye and look coincide, or up is parallel to the view direction, or not finite.
    #[error("degenerate camera: {0}")]
    Degenerate(String),
    /// Image size, height or field of view out of range.
    #[error("invalid camera option: {0}")]
    BadOption(String),
}

impl Camera {
    /// A camera from eye, look-at point and up vector.
    pub fn look_at(
        eye: DVec3,
        look: DVec3,
        up: DVec3,
        projection: Projection,
        width: u32,
        height: u32,
    ) -> Result<Self, CameraError> {
        if !(eye.is_finite() && look.is_finite() && up.is_finite()) {
            return Err(CameraError::Degenerate(
                "eye, look and up must be finite".into(),
            ));
        }
        let d = look - eye;
        if d.length() == 0.0 {
            return Err(CameraError::Degenerate(
                "--eye and --look coincide; move the eye away from the point it looks at".into(),
            ));
        }
        let forward = d.normalize();
        let r = forward.cross(up);
        if r.length() <= 1e-12 * up.length().max(1e-300) || up.length() == 0.0 {
            return Err(CameraError::Degenerate(
                "--up is parallel to the view direction (or zero); give an up vector across it"
                    .into(),
            ));
        }
        let right = r.normalize();
        let up_given = up;
        let up = right.cross(forward);
        if width == 0 || height == 0 || width > 32768 || height > 32768 {
            return Err(CameraError::BadOption(format!(
                "image size {width}x{height}; use 1..=32768 pixels per side"
            )));
        }
        match projection {
            Projection::Orthographic { height: h } if !(h.is_finite() && h > 0.0) => {
                return Err(CameraError::BadOption(format!(
                    "--ortho-height {} must be a positive world-unit height",
                    crate::num(h)
                )));
            }
            Projection::Perspective { fov_deg } if !(fov_deg > 0.0 && fov_deg < 179.0) => {
                return Err(CameraError::BadOption(format!(
                    "--fov {} must be in (0, 179) degrees",
                    crate::num(fov_deg)
                )));
            }
            _ => {}
        }
        Ok(Camera {
            eye,
            forward,
            right,
            up,
            look,
            up_given,
            projection,
            width,
            height,
        })
    }

    /// Orbit camera around `target`: azimuth about +z from +x, elevation above the xy plane
    /// (degrees), at `distance`; up is +z (or +y when looking straight down or up).
    pub fn orbit(
        target: DVec3,
        azimuth_deg: f64,
        elevation_deg: f64,
        distance: f64,
        projection: Projection,
        width: u32,
        height: u32,
    ) -> Result<Self, CameraError> {
        if !(distance.is_finite() && distance > 0.0) {
            return Err(CameraError::BadOption(format!(
                "orbit distance {} must be positive",
                crate::num(distance)
            )));
        }
        if !azimuth_deg.is_finite() {
            return Err(CameraError::BadOption(format!(
                "orbit azimuth {} must be a finite angle in degrees",
                crate::num(azimuth_deg)
            )));
        }
        // Beyond ±90° the eye passes over the pole with the up still +z: the image of the
        // opposite azimuth, turned upside down (an elevation of 1000° was taken as 280°).
        if !(-90.0..=90.0).contains(&elevation_deg) {
            return Err(CameraError::BadOption(format!(
                "orbit elevation {} must be within [-90, 90] degrees above the xy plane (a \
                 view from below is a negative elevation; turn with the azimuth)",
                crate::num(elevation_deg)
            )));
        }
        let (az, el) = (azimuth_deg.to_radians(), elevation_deg.to_radians());
        let dir = DVec3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
        let up = if el.cos().abs() < 1e-6 {
            DVec3::Y
        } else {
            DVec3::Z
        };
        Camera::look_at(
            target + distance * dir,
            target,
            up,
            projection,
            width,
            height,
        )
    }

    /// A default view that frames the box `[lo, hi]`: orthographic, from azimuth −60°,
    /// elevation 25°, with 5 % margin.
    pub fn framing(lo: DVec3, hi: DVec3, width: u32, height: u32) -> Result<Self, CameraError> {
        let c = 0.5 * (lo + hi);
        let radius = 0.5 * (hi - lo).length().max(1e-300);
        let aspect = width as f64 / height as f64;
        let h = 2.0 * radius * 1.05 / aspect.min(1.0);
        Camera::orbit(
            c,
            -60.0,
            25.0,
            3.0 * radius,
            Projection::Orthographic { height: h },
            width,
            height,
        )
    }

    /// Image-plane offsets of pixel position `(x, y)` in continuous pixel coordinates
    /// (pixel `(i, j)` has its centre at `(i + ½, j + ½)`), as multiples of `right`/`up`.
    #[inline(always)]
    fn plane(&self, x: f64, y: f64) -> (f64, f64) {
        let (w, h) = (self.width as f64, self.height as f64);
        let half = match self.projection {
            Projection::Orthographic { height } => 0.5 * height,
            Projection::Perspective { fov_deg } => (0.5 * fov_deg.to_radians()).tan(),
        };
        (
            (x / w - 0.5) * 2.0 * half * (w / h),
            (0.5 - y / h) * 2.0 * half,
        )
    }

    /// The ray through the centre of pixel `(i, j)`.
    pub fn pixel_ray(&self, i: u32, j: u32) -> Ray {
        self.ray_at(i as f64 + 0.5, j as f64 + 0.5)
    }

    /// The ray through continuous pixel position `(x, y)`.
    #[inline(always)]
    pub fn ray_at(&self, x: f64, y: f64) -> Ray {
        let (u, v) = self.plane(x, y);
        match self.projection {
            Projection::Orthographic { .. } => Ray {
                origin: self.eye + u * self.right + v * self.up,
                dir: self.forward,
            },
            Projection::Perspective { .. } => Ray {
                origin: self.eye,
                dir: (self.forward + u * self.right + v * self.up).normalize(),
            },
        }
    }

    /// Projects a world point to continuous pixel coordinates `(x, y)` and view depth along
    /// `forward` (for perspective, `None` behind the eye).
    pub fn project(&self, p: DVec3) -> Option<(f64, f64, f64)> {
        let q = p - self.eye;
        let depth = q.dot(self.forward);
        let (w, h) = (self.width as f64, self.height as f64);
        let (u, v) = match self.projection {
            Projection::Orthographic { height } => (
                q.dot(self.right) / (height * w / h),
                q.dot(self.up) / height,
            ),
            Projection::Perspective { fov_deg } => {
                if depth <= 0.0 {
                    return None;
                }
                let t = 2.0 * (0.5 * fov_deg.to_radians()).tan();
                (
                    q.dot(self.right) / (depth * t * w / h),
                    q.dot(self.up) / (depth * t),
                )
            }
        };
        Some(((u + 0.5) * w, (0.5 - v) * h, depth))
    }

    /// The options that rebuild this camera exactly (`--eye … --look … --up … --fov|--ortho-height … --size WxH`),
    /// to paste after `ptbench render` or `ptbench reference`; the pixel convention is in
    /// their `--help`.
    pub fn describe(&self) -> String {
        // `{}` of an f64 is its shortest exact round-trip, so the flags, pasted, rebuild
        // this camera through `look_at` bit for bit (the eye, look and up as given).
        let v = |p: DVec3| format!("{},{},{}", p.x, p.y, p.z);
        let proj = match self.projection {
            Projection::Orthographic { height } => format!("--ortho-height {height}"),
            Projection::Perspective { fov_deg } => format!("--fov {fov_deg}"),
        };
        format!(
            "--eye {} --look {} --up {} {proj} --size {}x{}",
            v(self.eye),
            v(self.look),
            v(self.up_given),
            self.width,
            self.height
        )
    }
}
