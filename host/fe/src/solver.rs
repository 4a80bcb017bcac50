//! gmsh and GetDP as child processes: one solve is a folder with the `.geo` and `.pro`, a mesh,
//! and what GetDP printed. Their exit status and their outputs are checked; a missing program is
//! an error naming its Debian package.

use crate::error::FeError;
use crate::getdp::{self, Drive};
use crate::model::Model;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The two programs, found on the `PATH`, with their versions.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Tools {
    /// The mesher.
    pub gmsh: PathBuf,
    /// Its version (`gmsh --version`).
    pub gmsh_version: String,
    /// The solver.
    pub getdp: PathBuf,
    /// Its version (`getdp --version`).
    pub getdp_version: String,
}

fn find(tool: &'static str, package: &'static str) -> Result<PathBuf, FeError> {
    let path = std::env::var_os("PATH").unwrap_or_default();
    std::env::split_paths(&path)
        .map(|d| d.join(tool))
        .find(|p| p.is_file())
        .ok_or(FeError::MissingTool { tool, package })
}

fn version(program: &Path) -> String {
    Command::new(program)
        .arg("--version")
        .output()
        .map(|o| {
            let text = [o.stdout, o.stderr].concat();
            String::from_utf8_lossy(&text)
                .lines()
                .next()
                .unwrap_or("")
                .trim()
                .to_string()
        })
        .unwrap_or_default()
}

impl Tools {
    /// Finds gmsh and getdp (Debian's packages `gmsh` and `getdp`).
    pub fn find() -> Result<Tools, FeError> {
        let gmsh = find("gmsh", "gmsh")?;
        let getdp = find("getdp", "getdp")?;
        Ok(Tools {
            gmsh_version: version(&gmsh),
            getdp_version: version(&getdp),
            gmsh,
            getdp,
        })
    }
}

/// What one solve gives.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// Each coil's flux linkage (Wb-turns), by coil index.
    pub flux_linkage_wb: Vec<f64>,
    /// The axial force on everything inside the force band (N), if the model has one.
    pub force_n: Option<f64>,
    /// The eddy-current power in the moving conductors (W), if any move.
    pub eddy_power_w: Option<f64>,
    /// Newton iterations (0 for a linear problem).
    pub iterations: usize,
    /// The mesh's node count.
    pub nodes: usize,
    /// Solved by Newton from the field at rest ([`getdp::Drive::from_rest`]).
    pub from_rest: bool,
}

/// The Newton loop's relative residual and iteration limit.
pub const NL_TOL: f64 = 1e-5;
/// At most this many Newton iterations.
pub const NL_ITER_MAX: usize = 60;

fn run(mut cmd: Command, program: &'static str, dir: &Path) -> Result<String, FeError> {
    let out = cmd
        .current_dir(dir)
        .output()
        .map_err(|e| FeError::Spawn { program, source: e })?;
    let log = [out.stdout.as_slice(), out.stderr.as_slice()].concat();
    let text = String::from_utf8_lossy(&log);
    // GetDP reports some errors with exit status 0: its "Error" lines count too.
    let error_line = text
        .lines()
        .find(|l| l.starts_with("Error") || l.contains("Error   :"))
        .map(str::to_string);
    if !out.status.success() || error_line.is_some() {
        let tail: Vec<&str> = text.lines().rev().take(6).collect();
        return Err(FeError::Solver {
            program,
            folder: dir.to_path_buf(),
            status: out.status.code(),
            message: error_line
                .unwrap_or_else(|| tail.into_iter().rev().collect::<Vec<_>>().join(" | ")),
        });
    }
    std::fs::write(dir.join(format!("{program}.log")), log.as_slice())
        .map_err(|e| FeError::io(dir, e))?;
    Ok(text.into_owned())
}

/// Meshes `model` in `dir` (which must exist) and returns the mesh file.
pub fn mesh(tools: &Tools, model: &Model, dir: &Path) -> Result<PathBuf, FeError> {
    model.check()?;
    let geo = dir.join("model.geo");
    std::fs::write(&geo, crate::gmsh::geo(model)).map_err(|e| FeError::io(&geo, e))?;
    let msh = dir.join("model.msh");
    let mut cmd = Command::new(&tools.gmsh);
    cmd.args([
        "-2",
        "-format",
        "msh22",
        "-nt",
        "1",
        "model.geo",
        "-o",
        "model.msh",
    ]);
    run(cmd, "gmsh", dir)?;
    Ok(msh)
}

/// Meshes and solves `model` under `drive` in `dir`.
pub fn solve(tools: &Tools, model: &Model, drive: &Drive, dir: &Path) -> Result<Solution, FeError> {
    let msh = mesh(tools, model, dir)?;
    solve_on(tools, model, drive, dir, &msh)
}

/// Solves `model` under `drive` on an existing mesh of it, in `dir`.
pub fn solve_on(
    tools: &Tools,
    model: &Model,
    drive: &Drive,
    dir: &Path,
    msh: &Path,
) -> Result<Solution, FeError> {
    for f in [getdp::FLUX_FILE, getdp::FORCE_FILE, getdp::POWER_FILE] {
        let _ = std::fs::remove_file(dir.join(f));
    }
    let pro = dir.join("model.pro");
    std::fs::write(&pro, getdp::pro(model, drive, NL_TOL, NL_ITER_MAX))
        .map_err(|e| FeError::io(&pro, e))?;
    // getdp runs in `dir`: the mesh is named by its absolute path.
    let msh = std::path::absolute(msh).map_err(|e| FeError::io(msh, e))?;
    let mut cmd = Command::new(&tools.getdp);
    cmd.arg("model.pro")
        .arg("-msh")
        .arg(&msh)
        .args(["-solve", "R", "-pos", "O", "-v", "3"]);
    let log = run(cmd, "getdp", dir)?;
    let read = |name: &str| -> Result<Option<Vec<f64>>, FeError> {
        let path = dir.join(name);
        match std::fs::read_to_string(&path) {
            Ok(text) => getdp::read_values(&text).map(Some).ok_or(FeError::Output {
                path,
                what: "a number on each line",
            }),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(FeError::io(&path, e)),
        }
    };
    let coils = model.coils().len();
    let flux = read(getdp::FLUX_FILE)?.unwrap_or_default();
    if flux.len() != coils {
        return Err(FeError::Output {
            path: dir.join(getdp::FLUX_FILE),
            what: "one flux linkage per coil",
        });
    }
    let force_n = match (model.force_band_m, read(getdp::FORCE_FILE)?) {
        (Some((ra, rb)), Some(v)) if v.len() == 1 => Some(v[0] / (rb - ra)),
        (None, _) => None,
        _ => {
            return Err(FeError::Output {
                path: dir.join(getdp::FORCE_FILE),
                what: "the force band's integral",
            })
        }
    };
    let eddy_power_w = read(getdp::POWER_FILE)?.and_then(|v| v.first().copied());
    let residuals: Vec<f64> = log
        .lines()
        .filter_map(|l| l.trim_start().strip_prefix(getdp::ITER_MARK))
        .filter_map(|l| l.split_whitespace().nth(1)?.parse().ok())
        .collect();
    let iterations = residuals.len().saturating_sub(1);
    if let Some(&last) = residuals.last() {
        // A NaN residual is no convergence either.
        if last.is_nan() || last > NL_TOL {
            return Err(FeError::NoConvergence {
                folder: dir.to_path_buf(),
                residual: last,
            });
        }
    }
    let nodes = count_nodes(&msh)?;
    Ok(Solution {
        flux_linkage_wb: flux,
        force_n,
        eddy_power_w,
        iterations,
        nodes,
        from_rest: drive.from_rest && drive.velocity_mps != 0.0,
    })
}

fn count_nodes(msh: &Path) -> Result<usize, FeError> {
    let text = std::fs::read_to_string(msh).map_err(|e| FeError::io(msh, e))?;
    let mut lines = text.lines().skip_while(|l| *l != "$Nodes").skip(1);
    lines
        .next()
        .and_then(|l| l.trim().parse().ok())
        .ok_or(FeError::Output {
            path: msh.to_path_buf(),
            what: "a $Nodes section (MSH 2.2)",
        })
}
