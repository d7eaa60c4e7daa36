//! What an image sweep measures: the sweep file (`ptbench sweep FILE.toml`), its axes, the
//! `only`/`exclude` rules, and the expansion into [`CaseSpec`]s, each with a stable key.
//!
//! ```toml
//! name = "tiny"                    # names the CSV (results/sweeps/<name>.csv)
//! runs = 3                         # timed frames per case: median, min, max
//! [[scenes]]
//! mesh = "prototype"               # a preset NAME[:TETS] or a mesh file
//! cameras = ["default", "orbit:4", { eye = [20.29, 16.55, 32.34], look = [3.27, 4.16, 2.86], up = [0, 1, 0], fov = 30 }]
//! [axes]                           # every axis is a list; absent axes take the default
//! tfs = ["smooth"]
//! methods = ["stein", "poly2"]
//! fits = ["slice", "lsq"]
//! precisions = ["f32", "u8"]
//! builds = ["direct"]
//! table_sizes = [256]
//! l_slices = [64]
//! l_axes = ["linear"]
//! framebuffers = ["f32"]
//! sorts = ["centroid", "mpvo"]
//! interps = ["screen", "perspective"]
//! sizes = ["320x240"]
//! devices = ["cpu"]
//! [[exclude]]                      # drop the cases that match every key
//! method = "poly2"
//! precision = "u8"
//! [[only]]                         # cases that match `if` must also match `then`
//! if = { method = "preint3d" }
//! then = { table_size = [64, 128] }
//! ```
//!
//! Options a method ignores are collapsed before the rules apply (a `stein` case has no fit,
//! precision, build or table size; `vertex-linear` has no interpolation mode), and equal
//! cases are kept once, so a sweep does not multiply what a method does not read.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::Context;
use fits::{Build, Fit, LAxis, MethodDesc, MethodKind, Precision, method_desc};
use serde::Deserialize;

/// The axes a rule may name, in the order of the CSV columns.
pub const AXES: &[&str] = &[
    "scene",
    "camera",
    "size",
    "tf",
    "method",
    "fit",
    "precision",
    "build",
    "table_size",
    "l_slices",
    "l_axis",
    "framebuffer",
    "sort",
    "interp",
    "device",
];

/// A list of a sweep file that must hold a value: an absent key takes ptbench's default,
/// but `methods = []` was taken as absent too, and swept poly2 unasked.
fn non_empty<'de, D, T>(d: D) -> Result<Vec<T>, D::Error>
where
    D: serde::Deserializer<'de>,
    T: Deserialize<'de>,
{
    let v = Vec::<T>::deserialize(d)?;
    if v.is_empty() {
        return Err(serde::de::Error::custom(
            "an empty list sweeps nothing; list at least one value, or leave the key out \
             for ptbench's default",
        ));
    }
    Ok(v)
}

/// A sweep file.
#[derive(Clone, Debug, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct SweepFile {
    /// Name of the sweep (the CSV is `<name>.csv`).
    pub name: Option<String>,
    /// Timed frames per case.
    pub runs: Option<usize>,
    /// The scenes.
    pub scenes: Vec<SceneSpec>,
    /// The option axes.
    pub axes: AxesSpec,
    /// Cases to drop.
    pub exclude: Vec<BTreeMap<String, toml::Value>>,
    /// Conditional restrictions.
    pub only: Vec<OnlyRule>,
}

/// One scene of a sweep.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneSpec {
    /// Label in the CSV (default: the mesh string, or the file stem).
    #[serde(default)]
    pub name: Option<String>,
    /// Preset `NAME[:TETS]` or a mesh file (relative paths are also tried under the data
    /// folder).
    pub mesh: String,
    /// PLOT3D solution file.
    #[serde(default)]
    pub q: Option<PathBuf>,
    /// Point scalar.
    #[serde(default)]
    pub scalar: Option<String>,
    /// Cameras (default: `["default"]`, the framing view).
    #[serde(default, deserialize_with = "non_empty")]
    pub cameras: Vec<CameraSpec>,
    /// Compare with the ray-cast reference (default true; false for timing-only scenes).
    #[serde(default)]
    pub reference: Option<bool>,
    /// Skip this scene (not an error) when its mesh file is absent, e.g. real data.
    #[serde(default)]
    pub optional: bool,
}

impl SceneSpec {
    /// The scene's label.
    pub fn label(&self) -> String {
        if let Some(n) = &self.name {
            return n.clone();
        }
        let p = Path::new(&self.mesh);
        if p.extension().is_some() {
            p.file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| self.mesh.clone())
        } else {
            self.mesh.clone()
        }
    }
}

/// The sweep file format, for `ptbench sweep --help`.
pub const FORMAT_HELP: &str = include_str!("../sweeps/FORMAT.md");

/// A camera of a scene: `"default"`, `"orbit:N"` (N views around the mesh centre),
/// `"orbit:N:fovDEG"` (the same under perspective), or an exact one.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum CameraSpec {
    /// `default` or `orbit:N`.
    Named(String),
    /// Exact camera.
    Exact(ExactCamera),
}

/// An exact camera of a sweep file (the options of `ptbench render --eye … --look … --up …
/// --fov|--ortho-height`).
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
pub struct ExactCamera {
    /// Eye position.
    pub eye: [f64; 3],
    /// Point looked at.
    pub look: [f64; 3],
    /// Up vector.
    #[serde(default = "default_up")]
    pub up: [f64; 3],
    /// Perspective vertical field of view, degrees.
    #[serde(default)]
    pub fov: Option<f64>,
    /// Orthographic height, world units (neither: the framing height).
    #[serde(default)]
    pub ortho_height: Option<f64>,
}

fn default_up() -> [f64; 3] {
    [0.0, 0.0, 1.0]
}

/// One camera after expansion (`orbit:4` gives four).
#[derive(Clone, Debug, PartialEq)]
pub enum CameraView {
    /// The framing view of [`renderers::camera::Camera::framing`].
    Default,
    /// View `k` of `n` around the mesh centre (azimuth `-60 + 360·k/n`, elevation 25).
    Orbit {
        /// Index.
        k: usize,
        /// Views in the orbit.
        n: usize,
        /// Perspective field of view, degrees (None: orthographic, the framing height).
        fov: Option<f64>,
    },
    /// Exact camera (eye, look, up, fov or ortho height).
    Exact(ExactCamera),
}

impl CameraView {
    /// The name in the CSV (`default`, `orbit:2/4`, `eye=..;look=..;..`).
    pub fn name(&self) -> String {
        match self {
            CameraView::Default => "default".into(),
            CameraView::Orbit { k, n, fov: None } => format!("orbit:{k}/{n}"),
            CameraView::Orbit { k, n, fov: Some(f) } => format!("orbit:{k}/{n}:fov{f}"),
            CameraView::Exact(ExactCamera {
                eye,
                look,
                up,
                fov,
                ortho_height,
            }) => {
                let v = |p: &[f64; 3]| format!("{},{},{}", p[0], p[1], p[2]);
                let proj = match (fov, ortho_height) {
                    (Some(f), _) => format!("fov={f}"),
                    (None, Some(h)) => format!("ortho={h}"),
                    (None, None) => "ortho=framing".into(),
                };
                format!("eye={};look={};up={};{proj}", v(eye), v(look), v(up))
            }
        }
    }

    /// The camera for a mesh with bounds `b` at `size`.
    pub fn camera(
        &self,
        b: renderers::mesh::Aabb,
        size: (u32, u32),
    ) -> anyhow::Result<renderers::camera::Camera> {
        self.args(size).camera(b)
    }

    /// This view as the command-line camera options, at `size`.
    pub fn args(&self, size: (u32, u32)) -> crate::camera_args::CameraArgs {
        let mut a = crate::camera_args::CameraArgs {
            size,
            ..Default::default()
        };
        match self {
            CameraView::Default => {}
            CameraView::Orbit { k, n, fov } => {
                a.azimuth = Some(-60.0 + 360.0 * *k as f64 / *n as f64);
                a.elevation = Some(25.0);
                a.fov = *fov;
            }
            CameraView::Exact(ExactCamera {
                eye,
                look,
                up,
                fov,
                ortho_height,
            }) => {
                a.eye = Some(glam::DVec3::from_array(*eye));
                a.look = Some(glam::DVec3::from_array(*look));
                a.up = Some(glam::DVec3::from_array(*up));
                a.fov = *fov;
                a.ortho_height = *ortho_height;
            }
        }
        a
    }
}

fn expand_cameras(specs: &[CameraSpec], scene: &str) -> anyhow::Result<Vec<CameraView>> {
    if specs.is_empty() {
        return Ok(vec![CameraView::Default]);
    }
    let mut out = Vec::new();
    for c in specs {
        match c {
            CameraSpec::Named(s) if s == "default" => out.push(CameraView::Default),
            CameraSpec::Named(s) => {
                let bad = || {
                    anyhow::anyhow!(
                        "scene '{scene}': camera '{s}' is not a camera; write \"default\", \
                         \"orbit:N\" (1..=360 orthographic views), \"orbit:N:fovDEG\" (perspective) \
                         or {{ eye = [x,y,z], look = [x,y,z], up = [x,y,z], fov = DEG }}"
                    )
                };
                let rest = s.strip_prefix("orbit:").ok_or_else(bad)?;
                let (n, fov) = match rest.split_once(':') {
                    Some((n, f)) => {
                        let f: f64 = f
                            .strip_prefix("fov")
                            .and_then(|f| f.parse().ok())
                            .filter(|f: &f64| *f > 0.0 && *f < 180.0)
                            .ok_or_else(bad)?;
                        (n, Some(f))
                    }
                    None => (rest, None),
                };
                let n = n
                    .parse::<usize>()
                    .ok()
                    .filter(|n| (1..=360).contains(n))
                    .ok_or_else(bad)?;
                out.extend((0..n).map(|k| CameraView::Orbit { k, n, fov }));
            }
            CameraSpec::Exact(e) => {
                anyhow::ensure!(
                    !(e.fov.is_some() && e.ortho_height.is_some()),
                    "scene '{scene}': a camera has both fov and ortho_height; give one"
                );
                out.push(CameraView::Exact(*e));
            }
        }
    }
    // Each view built once against a unit box, before any case runs: an exact camera's eye
    // at its look point, an up along the view or a bad fov was taken here and failed every
    // case of the camera at run time (`--list` showed them as cases to do). What such a
    // camera's failure says does not depend on the mesh (the eye's distance from the mesh,
    // which does, is checked when the case runs).
    let unit = renderers::mesh::Aabb {
        min: [0.0; 3],
        max: [1.0; 3],
    };
    for v in &out {
        let mut a = v.args((64, 48));
        // An eye far away (1e300) overflowed the view direction's length here and was refused
        // as "--up is parallel to the view direction": the eye brought to distance ~1 of its
        // look point, along the same direction, is the same camera for these checks.
        if let (Some(eye), Some(look)) = (a.eye, a.look) {
            let m = (eye - look).abs().max_element();
            if m.is_finite() && m > 1.0 {
                a.eye = Some((eye - look) / m);
                a.look = Some(glam::DVec3::ZERO);
            }
        }
        a.camera_at_any_distance(unit)
            .map_err(|e| anyhow::anyhow!("scene '{scene}': camera {}: {e:#}", v.name()))?;
    }
    Ok(out)
}

/// The option axes (every one a list).
#[derive(Clone, Debug, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct AxesSpec {
    /// TFs: built-in names or JSON files.
    #[serde(deserialize_with = "non_empty")]
    pub tfs: Vec<String>,
    /// Methods (registry names, `vertex-linear` included).
    #[serde(deserialize_with = "non_empty")]
    pub methods: Vec<String>,
    /// Fits of `poly*`.
    #[serde(deserialize_with = "non_empty")]
    pub fits: Vec<String>,
    /// Table precisions.
    #[serde(deserialize_with = "non_empty")]
    pub precisions: Vec<String>,
    /// Table builds.
    #[serde(deserialize_with = "non_empty")]
    pub builds: Vec<String>,
    /// Texels per scalar axis.
    #[serde(deserialize_with = "non_empty")]
    pub table_sizes: Vec<usize>,
    /// Thickness slices of `preint3d`.
    #[serde(deserialize_with = "non_empty")]
    pub l_slices: Vec<usize>,
    /// Thickness axes of `preint3d`.
    #[serde(deserialize_with = "non_empty")]
    pub l_axes: Vec<String>,
    /// Framebuffers (`f32`, `u8`).
    #[serde(deserialize_with = "non_empty")]
    pub framebuffers: Vec<String>,
    /// Sorts (`centroid`, `mpvo`).
    #[serde(deserialize_with = "non_empty")]
    pub sorts: Vec<String>,
    /// Interpolations (`screen`, `perspective`).
    #[serde(deserialize_with = "non_empty")]
    pub interps: Vec<String>,
    /// Image sizes `WxH`.
    #[serde(deserialize_with = "non_empty")]
    pub sizes: Vec<String>,
    /// Devices (`cpu`, `gpu`: the wgpu renderer).
    #[serde(deserialize_with = "non_empty")]
    pub devices: Vec<String>,
}

/// `only` rule: cases matching `if` must match `then`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OnlyRule {
    /// Condition.
    #[serde(rename = "if")]
    pub when: BTreeMap<String, toml::Value>,
    /// Requirement.
    pub then: BTreeMap<String, toml::Value>,
}

/// One case: everything a render depends on.
#[derive(Clone, Debug)]
pub struct CaseSpec {
    /// Index of the scene in the sweep.
    pub scene_index: usize,
    /// Scene label.
    pub scene: String,
    /// Camera.
    pub camera: CameraView,
    /// Image size.
    pub size: (u32, u32),
    /// TF name or file.
    pub tf: String,
    /// Registry entry.
    pub desc: &'static MethodDesc,
    /// Fit (poly*).
    pub fit: Option<Fit>,
    /// Precision (table methods).
    pub precision: Option<Precision>,
    /// Build (poly*, preint3d).
    pub build: Option<Build>,
    /// Texels per scalar axis (table methods).
    pub table_size: Option<usize>,
    /// Thickness slices (preint3d).
    pub l_slices: Option<usize>,
    /// Thickness axis (preint3d).
    pub l_axis: Option<LAxis>,
    /// Framebuffer.
    pub framebuffer: String,
    /// Sort.
    pub sort: String,
    /// Interpolation (`-` for vertex-linear).
    pub interp: String,
    /// Device.
    pub device: String,
}

impl PartialEq for CaseSpec {
    fn eq(&self, other: &Self) -> bool {
        self.scene_index == other.scene_index && self.options_text() == other.options_text()
    }
}

impl CaseSpec {
    /// The value of axis `name` as text (as rules and the CSV see it; `-` where unused).
    pub fn axis(&self, name: &str) -> String {
        let d = |o: Option<String>| o.unwrap_or_else(|| "-".into());
        match name {
            "scene" => self.scene.clone(),
            "camera" => self.camera.name(),
            "size" => format!("{}x{}", self.size.0, self.size.1),
            "tf" => self.tf.clone(),
            "method" => self.desc.name.into(),
            "fit" => d(self.fit.map(|f| f.name().into())),
            "precision" => d(self.precision.map(|p| p.name().into())),
            "build" => d(self.build.map(|b| b.name().into())),
            "table_size" => d(self.table_size.map(|n| n.to_string())),
            "l_slices" => d(self.l_slices.map(|n| n.to_string())),
            "l_axis" => d(self.l_axis.map(|a| a.name().into())),
            "framebuffer" => self.framebuffer.clone(),
            "sort" => self.sort.clone(),
            "interp" => self.interp.clone(),
            "device" => self.device.clone(),
            _ => unreachable!("axis names are checked against AXES"),
        }
    }

    /// The configuration label of the method (`poly2-slice-f32`), as `segments` names it.
    pub fn method_label(&self) -> String {
        crate::options::label(self.desc, &self.table_spec(1.0))
    }

    /// The table options (`l_max` given: the scene's largest thickness).
    pub fn table_spec(&self, l_max: f64) -> fits::TableSpec {
        let d = fits::TableSpec::default();
        fits::TableSpec {
            n_scalar: self.table_size.unwrap_or(d.n_scalar),
            n_thickness: self.l_slices.unwrap_or(d.n_thickness),
            l_max,
            fit: self.fit.unwrap_or(d.fit),
            precision: self.precision.unwrap_or(d.precision),
            build: self.build.unwrap_or(d.build),
            l_axis: self.l_axis.unwrap_or(d.l_axis),
            ..d
        }
    }

    /// Every option, `axis=value` joined by spaces: the text the key hashes (with the
    /// inputs' fingerprints).
    pub fn options_text(&self) -> String {
        AXES.iter()
            .map(|a| format!("{a}={}", self.axis(a)))
            .collect::<Vec<_>>()
            .join(" ")
    }
}

/// The values of an axis as set options.
fn some<T: Copy>(v: &[T]) -> Vec<Option<T>> {
    v.iter().copied().map(Some).collect()
}

/// Every case of `cases` once per value of an axis (`set` writes the value), in order.
fn product<T: Clone>(
    cases: Vec<CaseSpec>,
    values: &[T],
    set: impl Fn(&mut CaseSpec, T),
) -> Vec<CaseSpec> {
    let mut out = Vec::with_capacity(cases.len() * values.len());
    for c in cases {
        for v in values {
            let mut c = c.clone();
            set(&mut c, v.clone());
            out.push(c);
        }
    }
    out
}

/// Default axis values (what `ptbench render` does without options).
fn or_default<T: Clone>(v: &[T], d: T) -> Vec<T> {
    if v.is_empty() { vec![d] } else { v.to_vec() }
}

fn parse_all<T: std::str::FromStr<Err = String>>(
    v: &[String],
    axis: &str,
) -> anyhow::Result<Vec<T>> {
    v.iter()
        .map(|s| {
            s.parse::<T>()
                .map_err(|e| anyhow::anyhow!("axes.{axis}: {e}"))
        })
        .collect()
}

fn check_choice(v: &[String], axis: &str, allowed: &[&str]) -> anyhow::Result<()> {
    for s in v {
        anyhow::ensure!(
            allowed.contains(&s.as_str()),
            "axes.{axis}: '{s}' is not one of {}",
            allowed.join(", ")
        );
    }
    Ok(())
}

fn rule_values(v: &toml::Value) -> Vec<String> {
    let one = |x: &toml::Value| match x {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    };
    match v {
        toml::Value::Array(a) => a.iter().map(one).collect(),
        x => vec![one(x)],
    }
}

/// Checks a rule's axis names, and its values on the axes whose values are a fixed set
/// (a method, fit, precision, build, l_axis, framebuffer, sort, interp or device that does
/// not exist, or a size or count that is not one, can match no case: a typo that would
/// silently drop or keep cases; found by fuzzing, `framebuffer = "f47"`). `-` (an option
/// the method does not use) is a value of every axis. Scene, camera and TF values are
/// free-form, and may name what `run --quick` removed.
fn check_rule_keys(rule: &BTreeMap<String, toml::Value>, what: &str) -> anyhow::Result<()> {
    fn names<T: 'static>(all: &'static [T], name: fn(&T) -> &'static str) -> Vec<&'static str> {
        all.iter().map(name).collect()
    }
    for (k, v) in rule {
        anyhow::ensure!(
            AXES.contains(&k.as_str()),
            "{what}: '{k}' is not an axis; rules may name {}",
            AXES.join(", ")
        );
        let allowed: Vec<&str> = match k.as_str() {
            "method" => fits::METHODS.iter().map(|m| m.name).collect(),
            "fit" => names(Fit::ALL, |f| f.name()),
            "precision" => names(Precision::ALL, |p| p.name()),
            "build" => names(Build::ALL, |b| b.name()),
            "l_axis" => names(LAxis::ALL, |a| a.name()),
            "framebuffer" => vec!["f32", "f16", "u8"],
            "sort" => renderers::pt::SORTS.to_vec(),
            "interp" => vec!["screen", "perspective"],
            "device" => vec!["cpu", "gpu"],
            _ => Vec::new(),
        };
        for x in rule_values(v) {
            let ok = x == "-" // an option the case's method does not use
                || match k.as_str() {
                "size" => crate::camera_args::parse_size(&x).is_ok(),
                "table_size" | "l_slices" => x.parse::<usize>().is_ok(),
                _ if allowed.is_empty() => true,
                _ => allowed.contains(&x.as_str()),
            };
            anyhow::ensure!(
                ok,
                "{what}: {k} = '{x}' can match no case; {k} is {}",
                match k.as_str() {
                    "size" => "WIDTHxHEIGHT, e.g. 320x240".to_string(),
                    "table_size" | "l_slices" => "a whole number".to_string(),
                    _ => format!("one of {}", allowed.join(", ")),
                }
            );
        }
    }
    Ok(())
}

/// True when `case` has one of the listed values on every axis of `rule`. With
/// `unused_matches`, an option the case's method does not use (`-`) matches any value: an
/// `only` rule's `then` constrains only what a method reads.
/// A rule parsed: each axis it names with its values as strings.
type ParsedRule = Vec<(String, Vec<String>)>;

fn matches(case: &CaseSpec, rule: &[(String, Vec<String>)], unused_matches: bool) -> bool {
    rule.iter().all(|(k, vs)| {
        let x = case.axis(k);
        (unused_matches && x == "-") || vs.contains(&x)
    })
}

/// A rule with its values as strings, converted once per expansion (not once per case).
fn parsed(rule: &BTreeMap<String, toml::Value>) -> ParsedRule {
    rule.iter()
        .map(|(k, v)| (k.clone(), rule_values(v)))
        .collect()
}

/// The rules of a sweep file, parsed: see [`SweepFile::keeps`].
struct Rules {
    exclude: Vec<ParsedRule>,
    only: Vec<(ParsedRule, ParsedRule)>,
}

impl Rules {
    fn new(f: &SweepFile) -> Rules {
        Rules {
            exclude: f.exclude.iter().map(parsed).collect(),
            only: f
                .only
                .iter()
                .map(|r| (parsed(&r.when), parsed(&r.then)))
                .collect(),
        }
    }

    fn keeps(&self, c: &CaseSpec) -> bool {
        !self.exclude.iter().any(|r| matches(c, r, false))
            && self
                .only
                .iter()
                .all(|(when, then)| !matches(c, when, false) || matches(c, then, true))
    }
}

impl SweepFile {
    /// Reads and checks a sweep file.
    pub fn read(path: &Path) -> anyhow::Result<SweepFile> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("{}: cannot read the sweep file", path.display()))?;
        let f: SweepFile = toml::from_str(&text).map_err(|e| {
            anyhow::anyhow!(
                "{}: not a sweep file: {e}(see `ptbench sweep --help` for the format)",
                path.display()
            )
        })?;
        Ok(f)
    }

    /// Expands the cross product into cases (options a method ignores collapsed, rules
    /// applied, duplicates removed), in a deterministic order.
    pub fn expand(&self) -> anyhow::Result<Vec<CaseSpec>> {
        anyhow::ensure!(
            !self.scenes.is_empty(),
            "the sweep has no scenes; add [[scenes]] with mesh = \"prototype\" (or a file)"
        );
        // Two scenes of one label gave rows that the CSV, the plots and the summary cannot
        // tell apart (`scene=x` for a/x.vtk and b/x.vtk), or, of one mesh, two rows of one
        // case key, each run twice.
        for (j, b) in self.scenes.iter().enumerate() {
            if let Some(i) = self.scenes[..j].iter().position(|a| a.label() == b.label()) {
                let a = &self.scenes[i];
                anyhow::bail!(
                    "scenes {} (mesh = \"{}\") and {} (mesh = \"{}\") have one label, '{}', \
                     which the CSV's scene column would not tell apart; {}",
                    i + 1,
                    a.mesh,
                    j + 1,
                    b.mesh,
                    b.label(),
                    if a.mesh == b.mesh && a.q == b.q && a.scalar == b.scalar {
                        "list each camera of one mesh in one scene's cameras, or give the \
                         scenes different name = \"...\""
                    } else {
                        "give one of them name = \"...\""
                    }
                );
            }
        }
        let a = &self.axes;
        let tfs = or_default(&a.tfs, "smooth".to_string());
        let methods = or_default(&a.methods, "poly2".to_string());
        let descs: Vec<&'static MethodDesc> = methods
            .iter()
            .map(|m| method_desc(m).map_err(|e| anyhow::anyhow!("axes.methods: {e}")))
            .collect::<anyhow::Result<_>>()?;
        for d in &descs {
            anyhow::ensure!(
                !matches!(d.kind, MethodKind::Exact),
                "axes.methods: 'exact' is the per-segment quadrature (seconds per frame); use 'analytic' in image sweeps"
            );
        }
        let fits_: Vec<Fit> = parse_all(&or_default(&a.fits, "slice".into()), "fits")?;
        let precs: Vec<Precision> =
            parse_all(&or_default(&a.precisions, "f32".into()), "precisions")?;
        let builds: Vec<Build> = parse_all(&or_default(&a.builds, "direct".into()), "builds")?;
        let d = fits::TableSpec::default();
        let sizes_t = or_default(&a.table_sizes, d.n_scalar);
        for &n in &sizes_t {
            anyhow::ensure!(
                (2..=4096).contains(&n),
                "axes.table_sizes: {n} is out of range; use 2..=4096"
            );
        }
        let l_slices = or_default(&a.l_slices, d.n_thickness);
        for &n in &l_slices {
            anyhow::ensure!(
                (2..=4096).contains(&n),
                "axes.l_slices: {n} is out of range; use 2..=4096"
            );
        }
        let l_axes: Vec<LAxis> = parse_all(&or_default(&a.l_axes, "linear".into()), "l_axes")?;
        let fbs = or_default(&a.framebuffers, "f32".into());
        check_choice(&fbs, "framebuffers", &["f32", "f16", "u8"])?;
        let sorts = or_default(&a.sorts, "centroid".into());
        check_choice(&sorts, "sorts", renderers::pt::SORTS)?;
        let interps = or_default(&a.interps, "screen".into());
        check_choice(&interps, "interps", &["screen", "perspective"])?;
        let devices = or_default(&a.devices, "cpu".into());
        check_choice(&devices, "devices", &["cpu", "gpu"])?;
        let sizes: Vec<(u32, u32)> = or_default(&a.sizes, "320x240".into())
            .iter()
            .map(|s| {
                crate::camera_args::parse_size(s).map_err(|e| anyhow::anyhow!("axes.sizes: {e}"))
            })
            .collect::<anyhow::Result<_>>()?;
        for (i, r) in self.exclude.iter().enumerate() {
            check_rule_keys(r, &format!("exclude rule {}", i + 1))?;
        }
        for (i, r) in self.only.iter().enumerate() {
            check_rule_keys(&r.when, &format!("only rule {} (if)", i + 1))?;
            check_rule_keys(&r.then, &format!("only rule {} (then)", i + 1))?;
        }
        // The cross product, one axis at a time in the CSV's order (outer axes first); an
        // axis a method does not read stays `None` / `-` and is not multiplied.
        let (fit_ax, prec_ax, build_ax) = (some(&fits_), some(&precs), some(&builds));
        let (size_ax, ls_ax, la_ax) = (some(&sizes_t), some(&l_slices), some(&l_axes));
        let mut out: Vec<CaseSpec> = Vec::new();
        let mut seen = std::collections::HashSet::new();
        let rules = Rules::new(self);
        for (si, scene) in self.scenes.iter().enumerate() {
            for cam in expand_cameras(&scene.cameras, &scene.label())? {
                for &size in &sizes {
                    for tf in &tfs {
                        for &desc in &descs {
                            let is_3d = matches!(desc.kind, MethodKind::Preint3d);
                            let vertex_linear = matches!(desc.kind, MethodKind::VertexLinear);
                            let base = CaseSpec {
                                scene_index: si,
                                scene: scene.label(),
                                camera: cam.clone(),
                                size,
                                tf: tf.clone(),
                                desc,
                                fit: None,
                                precision: None,
                                build: None,
                                table_size: None,
                                l_slices: None,
                                l_axis: None,
                                framebuffer: String::new(),
                                sort: String::new(),
                                interp: "-".into(),
                                device: String::new(),
                            };
                            let mut cs = vec![base];
                            if desc.uses_fit() {
                                cs = product(cs, &fit_ax, |c, v| c.fit = v);
                            }
                            if desc.uses_tables() {
                                cs = product(cs, &prec_ax, |c, v| c.precision = v);
                            }
                            if desc.uses_build() {
                                cs = product(cs, &build_ax, |c, v| c.build = v);
                            }
                            // partial's Ψ table is TF-independent, but its size sets its error.
                            if desc.uses_tables() {
                                cs = product(cs, &size_ax, |c, v| c.table_size = v);
                            }
                            if is_3d {
                                cs = product(cs, &ls_ax, |c, v| c.l_slices = v);
                                cs = product(cs, &la_ax, |c, v| c.l_axis = v);
                            }
                            cs = product(cs, &fbs, |c, v| c.framebuffer = v);
                            cs = product(cs, &sorts, |c, v| c.sort = v);
                            if !vertex_linear {
                                cs = product(cs, &interps, |c, v| c.interp = v);
                            }
                            cs = product(cs, &devices, |c, v| c.device = v);
                            for c in cs {
                                if rules.keeps(&c) && seen.insert((si, c.options_text())) {
                                    out.push(c);
                                }
                            }
                        }
                    }
                }
            }
        }
        anyhow::ensure!(
            !out.is_empty(),
            "the rules exclude every case of the sweep; loosen [[exclude]] or [[only]]"
        );
        Ok(out)
    }

    /// True when no `exclude` rule matches and every applicable `only` rule holds.
    pub fn keeps(&self, c: &CaseSpec) -> bool {
        Rules::new(self).keeps(c)
    }
}

/// `--shard K/N`: which of N deterministic parts of the cases to run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// 1-based index.
    pub k: usize,
    /// Parts.
    pub n: usize,
}

impl Shard {
    /// True when case number `i` (in expansion order) belongs to this shard.
    pub fn owns(&self, i: usize) -> bool {
        i % self.n == self.k - 1
    }
}

/// Parses `K/N` with 1 ≤ K ≤ N.
pub fn parse_shard(s: &str) -> Result<Shard, String> {
    let bad = || {
        format!(
            "'{s}' is not a shard; write K/N with 1 <= K <= N, e.g. --shard $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT"
        )
    };
    let (k, n) = s.split_once('/').ok_or_else(bad)?;
    let k: usize = k.trim().parse().map_err(|_| bad())?;
    let n: usize = n.trim().parse().map_err(|_| bad())?;
    if k == 0 || n == 0 || k > n {
        return Err(bad());
    }
    Ok(Shard { k, n })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(text: &str) -> SweepFile {
        toml::from_str(text).unwrap()
    }

    #[test]
    fn ignored_options_are_collapsed_and_rules_apply() {
        let f = file(
            r#"
            [[scenes]]
            mesh = "prototype"
            [axes]
            methods = ["stein", "poly2", "preint3d", "vertex-linear"]
            fits = ["slice", "lsq"]
            precisions = ["f32", "u8"]
            interps = ["screen", "perspective"]
            [[exclude]]
            method = "preint3d"
            precision = "u8"
            [[only]]
            if = { method = "poly2" }
            then = { fit = "lsq" }
            "#,
        );
        let cases = f.expand().unwrap();
        let count = |m: &str| cases.iter().filter(|c| c.desc.name == m).count();
        // stein: 2 interps; poly2: lsq only × 2 precisions × 2 interps; preint3d: f32 × 2;
        // vertex-linear: one (no interpolation mode).
        assert_eq!(count("stein"), 2);
        assert_eq!(count("poly2"), 4);
        assert_eq!(count("preint3d"), 2);
        assert_eq!(count("vertex-linear"), 1);
        assert!(
            cases
                .iter()
                .all(|c| c.desc.name != "poly2" || c.fit == Some(Fit::Lsq))
        );
    }

    #[test]
    fn bad_files_name_what_is_wrong() {
        let f = file(
            r#"
            [[scenes]]
            mesh = "prototype"
            [[exclude]]
            methd = "stein"
            "#,
        );
        let e = f.expand().unwrap_err().to_string();
        assert!(e.contains("'methd' is not an axis"), "{e}");
        let f = file(
            r#"
            [[scenes]]
            mesh = "prototype"
            cameras = ["orbit:x"]
            "#,
        );
        assert!(f.expand().unwrap_err().to_string().contains("orbit:N"));
        assert!(toml::from_str::<SweepFile>("[axes]\nmethod = [\"stein\"]").is_err());
        assert!(parse_shard("0/2").is_err() && parse_shard("3/2").is_err());
        assert_eq!(parse_shard("2/3"), Ok(Shard { k: 2, n: 3 }));
    }

    #[test]
    fn orbit_expands_to_n_views() {
        let f = file(
            r#"
            [[scenes]]
            mesh = "prototype"
            cameras = ["default", "orbit:3"]
            "#,
        );
        let cases = f.expand().unwrap();
        assert_eq!(cases.len(), 4);
        assert_eq!(cases[3].camera.name(), "orbit:2/3");
    }
}
