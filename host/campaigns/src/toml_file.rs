//! A TOML input file read with its line numbers, so that an error names the file, the line and
//! the key (`recd sweep` files and `recd test` plans).

use crate::error::CampaignError;
use std::path::Path;

/// What kind of file it is: which error it gives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A `recd sweep` file ([`CampaignError::Sweep`]).
    Sweep,
    /// A `recd test` plan ([`CampaignError::Plan`]).
    Plan,
}

/// A file's text and where it came from.
#[derive(Debug, Clone, Copy)]
pub struct At<'a> {
    /// The file.
    pub path: &'a Path,
    /// Its text.
    pub text: &'a str,
    /// What kind of file.
    pub kind: Kind,
}

impl<'a> At<'a> {
    /// `text` of the file at `path`.
    pub fn new(path: &'a Path, text: &'a str, kind: Kind) -> Self {
        Self { path, text, kind }
    }

    /// The 1-based line of byte `offset` of the text.
    pub fn line(&self, offset: usize) -> usize {
        self.text[..offset.min(self.text.len())]
            .bytes()
            .filter(|&b| b == b'\n')
            .count()
            + 1
    }

    /// The error for `key` (empty: none) at `line`.
    pub fn err(&self, line: usize, key: &str, why: impl Into<String>) -> CampaignError {
        let (path, key, why) = (self.path.to_path_buf(), key.to_string(), why.into());
        match self.kind {
            Kind::Sweep => CampaignError::Sweep {
                path,
                line,
                key,
                why,
            },
            Kind::Plan => CampaignError::Plan {
                path,
                line,
                key,
                why,
            },
        }
    }

    /// The text as `T`; a syntax or shape error names its line.
    pub fn parse<T: serde::de::DeserializeOwned>(&self) -> Result<T, CampaignError> {
        toml::from_str(self.text).map_err(|e| {
            let line = e.span().map_or(0, |s| self.line(s.start));
            self.err(line, "", e.message())
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_count_from_one_and_errors_name_them() {
        let at = At::new(
            Path::new("p.toml"),
            "a = 1\nb = 2\n[c]\nd = x\n",
            Kind::Plan,
        );
        assert_eq!((at.line(0), at.line(6), at.line(1000)), (1, 2, 5));
        let e = at.parse::<toml::Table>().expect_err("bare x is not TOML");
        assert!(matches!(e, CampaignError::Plan { line: 4, .. }), "{e:?}");
        let e = At {
            kind: Kind::Sweep,
            ..at
        }
        .err(2, "b", "no");
        assert_eq!(e.to_string(), "p.toml: line 2, `b`: no");
    }
}
