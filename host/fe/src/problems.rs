//! The damper's FE problems, each a set of GetDP solves on the damper's model:
//! 1. magnetostatic, nonlinear iron, magnets only, over the piston position across one electrical
//!    period (two pitches): each phase's flux linkage ψ(z), hence the EMF constant dψ/dz with its
//!    harmonics, and the axial (cogging) force;
//! 2. magnetostatic with a small current in each phase in turn, on the magnets' operating point:
//!    the incremental inductance matrix;
//! 3. the stator tubes moving past the piston (the piston's frame, `σ v × B`), over speed: the
//!    eddy-current damping of the iron c_iron(v), which falls at high speed as the field is
//!    pushed out of the iron (skin effect).

use crate::damper::{Geometry, Layout, MeshLevel, Phase};
use crate::error::FeError;
use crate::getdp::Drive;
use crate::solver::{self, Tools};
pub use models::fe_reduction::{harmonics, EmfHarmonics};
use serde::Serialize;
use std::path::Path;

/// The flux linkages at one piston position.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FluxPoint {
    /// Piston position from centre.
    pub position_m: f64,
    /// Flux linkage of phases A, B, C (Wb-turns).
    pub phase_flux_wb: [f64; 3],
    /// Axial force on the piston (the cogging force), N.
    pub force_n: f64,
    /// Newton iterations of the solve.
    pub iterations: usize,
    /// Mesh nodes.
    pub nodes: usize,
}

fn phase_sums(layout: &Layout, coil_flux: &[f64]) -> [f64; 3] {
    let mut out = [0.0; 3];
    for (&(phase, sign), psi) in layout.coils.iter().zip(coil_flux) {
        out[phase.index()] += sign * psi;
    }
    out
}

fn folder(parent: &Path, name: &str) -> Result<std::path::PathBuf, FeError> {
    let dir = parent.join(name);
    std::fs::create_dir_all(&dir).map_err(|e| FeError::io(&dir, e))?;
    Ok(dir)
}

/// What every problem runs on: the solvers, the damper's geometry and layout, the mesh level,
/// how many solves at once, and the folder the solves' folders go in.
#[derive(Debug, Clone, Copy)]
pub struct Setup<'a> {
    /// gmsh and getdp.
    pub tools: &'a Tools,
    /// The geometry file's values.
    pub geometry: &'a Geometry,
    /// What they imply.
    pub layout: &'a Layout,
    /// The mesh level.
    pub level: MeshLevel,
    /// Solves at once.
    pub jobs: usize,
    /// The scratch folder.
    pub work: &'a Path,
}

/// Runs `f` on every item on up to `jobs` threads (each solve is a child process of its own, in a
/// folder of its own); results in the items' order. `on_done` is called as each finishes.
pub fn par_map<T: Sync, R: Send>(
    items: &[T],
    jobs: usize,
    on_done: &(dyn Fn() + Sync),
    f: impl Fn(usize, &T) -> Result<R, FeError> + Sync,
) -> Result<Vec<R>, FeError> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::sync::Mutex;
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<R, FeError>>>> =
        Mutex::new((0..items.len()).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..jobs.clamp(1, items.len().max(1)) {
            scope.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                let Some(item) = items.get(k) else { break };
                let r = f(k, item);
                let failed = r.is_err();
                if let Ok(mut all) = results.lock() {
                    all[k] = Some(r);
                }
                on_done();
                if failed {
                    // The others stop taking new items: one failure fails the problem.
                    next.store(items.len(), Ordering::Relaxed);
                    break;
                }
            });
        }
    });
    let all = results.into_inner().unwrap_or_default();
    let mut out = Vec::with_capacity(items.len());
    let mut first_error = None;
    for r in all {
        match r {
            Some(Ok(v)) => out.push(v),
            Some(Err(e)) => {
                first_error.get_or_insert(e);
            }
            None => {}
        }
    }
    match first_error {
        Some(e) => Err(e),
        None => Ok(out),
    }
}

/// Problem 1 at `positions` piston positions evenly over one electrical period, `[-τ_p, τ_p)`,
/// on `jobs` threads.
pub fn flux_sweep(
    setup: Setup<'_>,
    positions: usize,
    on_solve: &(dyn Fn() + Sync),
) -> Result<Vec<FluxPoint>, FeError> {
    let Setup {
        tools,
        geometry,
        layout,
        level,
        jobs,
        work,
    } = setup;
    let xs: Vec<f64> = (0..positions)
        .map(|k| -layout.pitch_m + 2.0 * layout.pitch_m * k as f64 / positions as f64)
        .collect();
    par_map(&xs, jobs, on_solve, |k, &x| {
        let model = geometry.model(layout, x, level, false);
        let dir = folder(work, &format!("flux-{k:03}"))?;
        let sol = solver::solve(tools, &model, &Drive::magnets(), &dir)?;
        Ok(FluxPoint {
            position_m: x,
            phase_flux_wb: phase_sums(layout, &sol.flux_linkage_wb),
            force_n: sol.force_n.unwrap_or(0.0),
            iterations: sol.iterations,
            nodes: sol.nodes,
        })
    })
}

/// The inductance matrix at the magnets' operating point.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Inductance {
    /// `L[i][j]` = ∂ψ_i/∂i_j (H), phases A, B, C.
    pub matrix_h: [[f64; 3]; 3],
    /// The mean self-inductance.
    pub self_h: f64,
    /// The mean mutual inductance.
    pub mutual_h: f64,
    /// The inductance a phase presents in a balanced three-phase set: L_s − M.
    pub phase_h: f64,
    /// The current step (A).
    pub step_a: f64,
}

/// Problem 2 at the centre position, by a step of `step_a` in each phase (the four solves on one
/// mesh, on `jobs` threads).
pub fn inductance(
    setup: Setup<'_>,
    step_a: f64,
    on_solve: &(dyn Fn() + Sync),
) -> Result<Inductance, FeError> {
    let Setup {
        tools,
        geometry,
        layout,
        level,
        jobs,
        work,
    } = setup;
    let model = geometry.model(layout, 0.0, level, false);
    let mesh_dir = folder(work, "inductance")?;
    let msh = solver::mesh(tools, &model, &mesh_dir)?;
    // None: the magnets alone; Some(j): a step in phase j.
    let cases: Vec<Option<Phase>> = std::iter::once(None).chain(Phase::ALL.map(Some)).collect();
    let psi = par_map(&cases, jobs, on_solve, |k, case| {
        let currents = layout
            .coils
            .iter()
            .map(|&(p, sign)| if Some(p) == *case { sign * step_a } else { 0.0 })
            .collect();
        let drive = Drive {
            magnets: true,
            coil_currents_a: currents,
            velocity_mps: 0.0,
            from_rest: false,
        };
        let dir = folder(&mesh_dir, &format!("case-{k}"))?;
        let sol = solver::solve_on(tools, &model, &drive, &dir, &msh)?;
        Ok(phase_sums(layout, &sol.flux_linkage_wb))
    })?;
    let mut matrix_h = [[0.0; 3]; 3];
    for j in 0..3 {
        for i in 0..3 {
            matrix_h[i][j] = (psi[j + 1][i] - psi[0][i]) / step_a;
        }
    }
    let self_h = (0..3).map(|i| matrix_h[i][i]).sum::<f64>() / 3.0;
    let mutual_h = (matrix_h[0][1]
        + matrix_h[1][0]
        + matrix_h[0][2]
        + matrix_h[2][0]
        + matrix_h[1][2]
        + matrix_h[2][1])
        / 6.0;
    Ok(Inductance {
        matrix_h,
        self_h,
        mutual_h,
        phase_h: self_h - mutual_h,
        step_a,
    })
}

/// The iron's eddy-current damping at one speed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EddyPoint {
    /// Piston speed.
    pub speed_mps: f64,
    /// P / v² from the eddy-current power in the tubes (N·s/m).
    pub damping_ns_per_m: f64,
    /// −F / v from the axial force on the piston (N·s/m): the same number by another route.
    pub force_damping_ns_per_m: f64,
    /// Newton iterations (of the moving loop, for a solve from rest).
    pub iterations: usize,
    /// Solved from the field at rest, after Newton from the linear field did not converge.
    pub from_rest: bool,
}

/// Problem 3 at the centre position for each speed of `speeds_mps` (on one mesh, `jobs` threads).
/// A moving solve whose Newton loop does not converge is solved again from the field at rest
/// ([`Drive::from_rest`], in `speed-NN-from-rest/` beside the failed one, whose folder stays);
/// only a solve that converged is reported.
pub fn eddy_sweep(
    setup: Setup<'_>,
    speeds_mps: &[f64],
    on_solve: &(dyn Fn() + Sync),
) -> Result<Vec<EddyPoint>, FeError> {
    let Setup {
        tools,
        geometry,
        layout,
        level,
        jobs,
        work,
    } = setup;
    let model = geometry.model(layout, 0.0, level, true);
    let mesh_dir = folder(work, "eddy")?;
    let msh = solver::mesh(tools, &model, &mesh_dir)?;
    // Speed 0 first: the force at rest (the cogging force at this position) is subtracted.
    let speeds: Vec<f64> = std::iter::once(0.0)
        .chain(speeds_mps.iter().copied())
        .collect();
    let sols = par_map(&speeds, jobs, on_solve, |k, &v| {
        // The piston moves at +v: in its frame the tubes move at −v.
        let drive = Drive {
            magnets: true,
            coil_currents_a: Vec::new(),
            velocity_mps: -v,
            from_rest: false,
        };
        let dir = folder(&mesh_dir, &format!("speed-{k:02}"))?;
        match solver::solve_on(tools, &model, &drive, &dir, &msh) {
            // Newton from the linear field can wander off with the motional term (the fine
            // mesh at 0.05 m/s: 60 iterations, 1.1e-2); from the field at rest it converges.
            // The failed attempt's folder stays beside the one that replaces it.
            Err(FeError::NoConvergence {
                folder: failed,
                residual,
            }) if v != 0.0 => {
                tracing::warn!(folder = %failed.display(), residual, "Newton did not converge: solving again from the field at rest");
                let drive = Drive {
                    from_rest: true,
                    ..drive
                };
                let dir = folder(&mesh_dir, &format!("speed-{k:02}-from-rest"))?;
                solver::solve_on(tools, &model, &drive, &dir, &msh)
            }
            other => other,
        }
    })?;
    let f0 = sols[0].force_n.unwrap_or(0.0);
    Ok(speeds[1..]
        .iter()
        .zip(&sols[1..])
        .map(|(&v, sol)| EddyPoint {
            speed_mps: v,
            damping_ns_per_m: sol.eddy_power_w.unwrap_or(0.0) / (v * v),
            force_damping_ns_per_m: -(sol.force_n.unwrap_or(0.0) - f0) / v,
            iterations: sol.iterations,
            from_rest: sol.from_rest,
        })
        .collect())
}

/// The whole damper from one module's results: `modules` identical modules, magnetically apart
/// (the spacers between them are not modelled, so the field leaking past a module's end poles
/// into the next is neglected), each phase's coils of all modules in series. Flux linkage,
/// cogging force, inductance and eddy damping all add up module by module.
pub fn in_series(
    modules: usize,
    flux: &mut [FluxPoint],
    inductance: &mut Inductance,
    iron: &mut [EddyPoint],
) {
    let m = modules as f64;
    for f in flux {
        f.phase_flux_wb = f.phase_flux_wb.map(|psi| m * psi);
        f.force_n *= m;
    }
    for row in &mut inductance.matrix_h {
        *row = row.map(|l| m * l);
    }
    inductance.self_h *= m;
    inductance.mutual_h *= m;
    inductance.phase_h *= m;
    for e in iron {
        e.damping_ns_per_m *= m;
        e.force_damping_ns_per_m *= m;
    }
}
