//! Physics of the regenerative eddy-current (REC) damper hardware-in-the-loop system.
//!
//! This crate is the plant and its yardsticks: the paper's 2-DoF quarter car (Table 1), ISO 8608
//! roads, the ISO 2631 comfort filter of eq. 10, the road-holding index, the hydraulic reference
//! damper, a passive linear damper, the reduced-order 3-phase REC damper with inductance and
//! its power split, the NEDC and CSV drive cycles, the calibration of the REC model from
//! FE result tables by least squares (nalgebra), the reduction of FE results (flux linkage,
//! inductance, iron damping, computed by `recd-fe`) to such a table through the time-domain
//! three-phase circuit ([`fe_reduction`]), and the closed-form electromagnetic references the FE
//! is checked against ([`em_analytic`]).
//!
//! What it must never do: read a clock, touch a socket or file (the shipped FE table is compiled
//! in), or allocate in the per-tick path ([`plant::Plant::step`], [`sim::Simulation::tick`],
//! [`road::RoadGenerator::advance`], [`comfort::ComfortFilter::step`]). Time is always an input.
//! Every quantity carries its unit in its name (`_m`, `_mps`, `_n`, `_ohm`, `_w`, ...).

pub mod calibrate;
pub mod comfort;
pub mod cycle;
pub mod damper;
pub mod em_analytic;
pub mod fe_reduction;
pub mod metrics;
pub mod params;
pub mod plant;
pub mod quarter_car;
pub mod rig;
pub mod rng;
pub mod road;
pub mod sim;
pub mod thermal;

pub use damper::{DamperModel, HydraulicParams, RecParams};
pub use params::Params;
pub use plant::{PhaseLoads, Plant, PlantSample};
pub use road::RoadClass;
pub use sim::{SimConfig, Simulation, SpeedProfile};
