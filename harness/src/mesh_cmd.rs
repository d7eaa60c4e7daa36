//! The mesh commands: `ptbench mesh-info MESH` and `ptbench export MESH --out F.vtk`, and
//! [`MeshArgs`], the `--mesh PATH|PRESET` option group that every command flattens.

use anyhow::Context;
use renderers::Mesh;
use renderers::generate::{DEFAULT_SEED, PRESETS};
use renderers::io::{VtkEncoding, write_vtk};
use renderers::mesh::min_height;
use renderers::source::{LoadTimes, MeshSource, load_timed};
use std::path::{Path, PathBuf};

/// The environment variable that names the real-data folder when `--data-dir` is absent.
pub const DATA_DIR_ENV: &str = "PTBENCH_DATA_DIR";

/// Options that go with a mesh name (flattened into every command that takes one).
#[derive(clap::Args, Debug, Clone, Default)]
pub struct MeshOpts {
    /// PLOT3D solution (`.q`) file for a PLOT3D grid; gives the scalars density,
    /// momentum-x|y|z, energy, velocity-magnitude and pressure (γ = 1.4; energy and pressure
    /// only where the file stores the energy, not all zeros).
    #[arg(long, value_name = "PATH")]
    pub q: Option<PathBuf>,
    /// Point scalar to render (default: the format's natural one: the first one-component
    /// VTK array, PLOT3D density unless constant, the first Exodus nodal variable, the
    /// generated field). `mesh-info` lists the names.
    #[arg(long, value_name = "NAME")]
    pub scalar: Option<String>,
    /// Folder of the real data sets; relative mesh paths are also tried under it.
    /// Default: $PTBENCH_DATA_DIR, else ../shared/data when it exists.
    #[arg(long, value_name = "DIR")]
    pub data_dir: Option<PathBuf>,
    /// Seed of generated meshes (jitter).
    #[arg(long, allow_hyphen_values = true, default_value_t = DEFAULT_SEED, value_parser = crate::options::parse_count::<u64>)]
    pub seed: u64,
}

/// `--mesh PATH|PRESET` with its options, for commands that render or sample a mesh.
#[derive(clap::Args, Debug, Clone)]
pub struct MeshArgs {
    /// Mesh: a file (legacy VTK by its `# vtk DataFile` header, Exodus II by `CDF`,
    /// otherwise PLOT3D with --q) or a generated preset `NAME[:TETS]` (see mesh-info --help).
    #[arg(long, value_name = "PATH|PRESET", default_value = "prototype")]
    pub mesh: String,
    /// Mesh options.
    #[command(flatten)]
    pub opts: MeshOpts,
}

impl MeshOpts {
    /// The data folder: `--data-dir`, else `$PTBENCH_DATA_DIR`, else `../shared/data` if it
    /// exists.
    pub fn data_dir(&self) -> Option<PathBuf> {
        self.data_dir
            .clone()
            .or_else(|| std::env::var_os(DATA_DIR_ENV).map(PathBuf::from))
            .or_else(|| {
                let p = Path::new("../shared/data");
                p.is_dir().then(|| p.to_path_buf())
            })
    }

    /// Resolves `spec` to a file or preset.
    pub fn source(&self, spec: &str) -> anyhow::Result<MeshSource> {
        if let Some(d) = &self.data_dir {
            anyhow::ensure!(
                d.is_dir(),
                "--data-dir {}: no such folder; give the folder that holds the real data sets",
                d.display()
            );
        }
        Ok(MeshSource::parse(
            spec,
            self.q.as_deref(),
            self.data_dir().as_deref(),
        )?)
    }

    /// Loads and indexes `spec`, with timings, and prints the validation report's warning
    /// and note (folded cells, zero-volume cells) to stderr.
    pub fn load(&self, spec: &str) -> anyhow::Result<(Mesh, LoadTimes)> {
        let r = self.load_quietly(spec)?;
        if let Some(w) = r.0.report().warning() {
            crate::errln!("{w}");
        }
        if let Some(n) = r.0.report().note() {
            crate::errln!("{n}");
        }
        Ok(r)
    }

    /// [`MeshOpts::load`] without the warning and note: for `mesh-info`, whose output is the
    /// full validation report (the note would point at `mesh-info` itself).
    pub fn load_quietly(&self, spec: &str) -> anyhow::Result<(Mesh, LoadTimes)> {
        let src = self.source(spec)?;
        load_timed(&src, self.scalar.as_deref(), self.seed)
            .with_context(|| format!("loading mesh '{spec}'"))
    }
}

impl MeshArgs {
    /// Loads and indexes the mesh.
    pub fn load(&self) -> anyhow::Result<Mesh> {
        Ok(self.opts.load(&self.mesh)?.0)
    }
}

fn presets_help() -> String {
    let mut s = String::from("Presets (NAME or NAME:TETS):\n");
    for p in PRESETS {
        s.push_str(&format!("  {:<15} {}\n", p.name, p.about));
    }
    s
}

/// The mesh of `mesh-info` and `export`: the first argument, or `--mesh` as every other
/// command spells it (a new user's first try was `mesh-info --mesh …`).
#[derive(clap::Args, Debug, Clone)]
pub struct MeshSpec {
    /// Mesh file or preset `NAME[:TETS]`.
    #[arg(value_name = "MESH", required_unless_present = "mesh_opt")]
    pub mesh: Option<String>,
    /// The same as MESH, spelt as the other commands take it.
    #[arg(long = "mesh", value_name = "PATH|PRESET", conflicts_with = "mesh")]
    pub mesh_opt: Option<String>,
}

impl MeshSpec {
    /// The mesh given as MESH, else as `--mesh`.
    pub fn new(spec: &str) -> Self {
        MeshSpec {
            mesh: Some(spec.to_string()),
            mesh_opt: None,
        }
    }

    /// The mesh given (clap requires one of the two).
    pub fn get(&self) -> &str {
        self.mesh
            .as_deref()
            .or(self.mesh_opt.as_deref())
            .unwrap_or_default()
    }
}

/// `ptbench mesh-info`: counts, bounds, scalar range, thickness, validation, timings.
#[derive(clap::Args, Debug, Clone)]
#[command(after_help = presets_help())]
pub struct MeshInfoArgs {
    /// The mesh.
    #[command(flatten)]
    pub mesh: MeshSpec,
    /// Mesh options.
    #[command(flatten)]
    pub opts: MeshOpts,
}

/// `ptbench export`: write a mesh (file or preset) as legacy VTK for ParaView.
#[derive(clap::Args, Debug, Clone)]
#[command(after_help = presets_help())]
pub struct ExportArgs {
    /// The mesh.
    #[command(flatten)]
    pub mesh: MeshSpec,
    /// Mesh options.
    #[command(flatten)]
    pub opts: MeshOpts,
    /// Output `.vtk` file.
    #[arg(long, value_name = "F.vtk")]
    pub out: PathBuf,
    /// Write ASCII instead of big-endian binary.
    #[arg(long)]
    pub ascii: bool,
}

/// Summary statistics of a sample.
fn stats(mut v: Vec<f64>) -> (f64, f64, f64, f64) {
    v.sort_unstable_by(f64::total_cmp);
    let n = v.len().max(1);
    let mean = v.iter().sum::<f64>() / n as f64;
    (
        v.first().copied().unwrap_or(0.0),
        mean,
        v.get(v.len() / 2).copied().unwrap_or(0.0),
        v.last().copied().unwrap_or(0.0),
    )
}

/// The text that `mesh-info` prints.
pub fn mesh_info_text(mesh: &Mesh, times: &LoadTimes) -> String {
    let mut s = String::new();
    let b = mesh.bounds();
    let nt = mesh.tets().len();
    let nb = mesh.boundary_faces().len();
    s.push_str(&format!("mesh: {}\n", mesh.source()));
    s.push_str(&format!(
        "points: {} ({} used)\ntetrahedra: {nt}\nfaces: {} interior, {nb} boundary\n",
        mesh.positions().len(),
        mesh.used_points(),
        (4 * nt - nb) / 2
    ));
    s.push_str(&format!(
        "bounds: x [{:.6}, {:.6}]  y [{:.6}, {:.6}]  z [{:.6}, {:.6}]  (diagonal {:.6})\n",
        b.min[0],
        b.max[0],
        b.min[1],
        b.max[1],
        b.min[2],
        b.max[2],
        b.diagonal()
    ));
    let (lo, hi) = mesh.scalar_range();
    s.push_str(&format!(
        "scalar: {} in [{}, {}]\nscalars available: {}\n",
        mesh.scalar_name(),
        crate::options::num(lo),
        crate::options::num(hi),
        mesh.fields()
            .iter()
            .map(|f| f.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    ));
    // Withheld scalars, those that share a reason on one line.
    for group in mesh.withheld().chunk_by(|a, b| a.reason == b.reason) {
        let names: Vec<&str> = group.iter().map(|w| w.name.as_str()).collect();
        s.push_str(&format!(
            "scalars not offered: {}: {}\n",
            names.join(", "),
            group[0].reason
        ));
    }
    let (mn, mean, med, mx) = stats(mesh.thickness().to_vec());
    s.push_str(&format!(
        "thickness l_max (longest edge): min {mn:.4e}, mean {mean:.4e}, median {med:.4e}, max {mx:.4e}\n"
    ));
    let heights: Vec<f64> = mesh
        .tets()
        .iter()
        .map(|&t| min_height(mesh.positions(), t))
        .collect();
    let (mn, mean, med, mx) = stats(heights);
    s.push_str(&format!(
        "smallest height per tet:        min {mn:.4e}, mean {mean:.4e}, median {med:.4e}, max {mx:.4e}\n"
    ));
    s.push_str(&mesh.report().to_string());
    s.push_str(&format!(
        "time: read {:.1} ms, validate+index {:.1} ms, total {:.1} ms\n",
        1e3 * times.read.as_secs_f64(),
        1e3 * times.index.as_secs_f64(),
        1e3 * (times.read + times.index).as_secs_f64()
    ));
    s
}

/// Runs `ptbench mesh-info`.
pub fn run_mesh_info(args: &MeshInfoArgs) -> anyhow::Result<()> {
    let (mesh, times) = args.opts.load_quietly(args.mesh.get())?;
    crate::out!("{}", mesh_info_text(&mesh, &times));
    Ok(())
}

/// Runs `ptbench export`.
pub fn run_export(args: &ExportArgs) -> anyhow::Result<()> {
    let mut inputs = Vec::new();
    if let Some(p) = crate::outputs::existing_file(args.mesh.get()) {
        inputs.push(("MESH", p));
    }
    if let Some(q) = &args.opts.q {
        inputs.push(("--q", q.as_path()));
    }
    crate::outputs::check_distinct(&inputs, &[("--out", &args.out)])?;
    crate::outputs::check_data_extension("--out", &args.out, "vtk", "legacy VTK")?;
    crate::outputs::check_folder("--out", &args.out, false)?;
    let (mesh, _) = args.opts.load(args.mesh.get())?;
    let enc = if args.ascii {
        VtkEncoding::Ascii
    } else {
        VtkEncoding::Binary
    };
    write_vtk(&mesh, &args.out, enc)?;
    crate::outln!(
        "wrote {} ({} points, {} tetrahedra, {} point scalars)",
        args.out.display(),
        mesh.positions().len(),
        mesh.tets().len(),
        mesh.fields().len()
    );
    Ok(())
}
