//! What a sweep's keys override: `recd params`' document for `recd sim` cases, the geometry
//! file for `recd fe` ones (`[sweep] case`), and the header keys each kind refuses; the hash of
//! case ids and sweeps.

use super::file::Header;
use crate::error::CampaignError;
use crate::toml_file::At;
use recd_engine::files;
use recd_engine::params::RunParams;
use std::path::Path;

/// What a sweep's cases are (`[sweep] case`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CaseKind {
    /// `recd sim` runs (the default).
    Sim,
    /// `recd fe` runs on a geometry ([`super::fe_case`]).
    Fe,
}

/// The base a sweep's keys override, and the text its hash covers.
pub(crate) struct Base {
    /// `recd params`' document, or an FE sweep's geometry file, as a table.
    pub(crate) table: toml::Table,
    /// Which of the two.
    pub(crate) kind: CaseKind,
}

/// `[sweep] case`, and the header keys the other kind refuses.
pub(super) fn kind_of(at: &At<'_>, h: &Header) -> Result<CaseKind, CampaignError> {
    let kind = match &h.case {
        None => CaseKind::Sim,
        Some(c) => match c.get_ref().as_str() {
            "sim" => CaseKind::Sim,
            "fe" => CaseKind::Fe,
            other => {
                return Err(at.err(
                    at.line(c.span().start),
                    "case",
                    format!("`{other}`: sim (the default) or fe"),
                ))
            }
        },
    };
    let refuse = |span: std::ops::Range<usize>, key: &str, why: &str| {
        Err(at.err(at.line(span.start), key, why))
    };
    match kind {
        CaseKind::Sim => {
            if let Some(g) = &h.geometry {
                return refuse(
                    g.span(),
                    "geometry",
                    "a geometry file is for `case = \"fe\"`",
                );
            }
        }
        CaseKind::Fe => {
            if let Some(p) = &h.params {
                return refuse(
                    p.span(),
                    "params",
                    "an FE sweep's base is its `geometry` file",
                );
            }
            if let Some(r) = &h.replicates {
                return refuse(
                    r.span(),
                    "replicates",
                    "an FE solve is deterministic: one replicate",
                );
            }
            if h.seed.is_some() {
                return Err(at.err(1, "seed", "an FE sweep has no road and no seed"));
            }
        }
    }
    Ok(kind)
}

/// The base table (parameters or geometry) and the text the hash covers.
pub(super) fn base_of(
    h: &Header,
    kind: CaseKind,
    dir: &Path,
) -> Result<(String, toml::Table), CampaignError> {
    let text = match kind {
        CaseKind::Sim => match &h.params {
            Some(p) => RunParams::load(Some(&dir.join(p.get_ref())))?,
            None => RunParams::default(),
        }
        .to_toml(),
        CaseKind::Fe => match &h.geometry {
            Some(p) => {
                let path = dir.join(p.get_ref());
                // Read and checked as `recd fe --geometry` reads it.
                recd_fe::damper::Geometry::read(&path)
                    .map_err(|e| CampaignError::Parameters(e.to_string()))?;
                files::read_text(&path)?
            }
            None => recd_fe::damper::SHIPPED_GEOMETRY.to_string(),
        },
    };
    let table = text
        .parse()
        .map_err(|e: toml::de::Error| CampaignError::Parameters(e.to_string()))?;
    Ok((text, table))
}

/// FNV-1a, 64 bit, with splitmix64's finaliser so that settings that differ in their last byte
/// (replicates 0 and 1) get ids that differ everywhere: a stable hash for ids, not for security.
pub(super) struct Fnv(u64);

impl Fnv {
    pub(super) fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }

    pub(super) fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 ^= u64::from(*b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }

    pub(super) fn finish(&self) -> u64 {
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
}
