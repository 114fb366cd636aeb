//! `--grid AXIS=N,...` and `--grid-scale F`: the grid a run solves on, as the user overrides it.

use crate::check::hir::Hir;

/// `--grid AXIS=N,...` or `--grid-scale F`.
#[derive(Clone, Debug, PartialEq)]
pub enum GridOverride {
    Counts(Vec<(String, usize)>),
    Scale(f64),
}

impl GridOverride {
    /// Parse `x=11,y=11,theta=11`.
    pub fn parse_counts(s: &str) -> Result<GridOverride, String> {
        let mut out = Vec::new();
        for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let (name, n) = part
                .split_once('=')
                .ok_or_else(|| format!("`{part}` is not AXIS=N (e.g. `--grid x=11,y=11`)"))?;
            let n: usize =
                n.trim().parse().map_err(|_| format!("`{}` in `{part}` is not a node count", n.trim()))?;
            if n < 2 {
                return Err(format!("axis `{}` needs at least 2 nodes, not {n}", name.trim()));
            }
            out.push((name.trim().to_string(), n));
        }
        if out.is_empty() {
            return Err("`--grid` needs at least one AXIS=N".into());
        }
        Ok(GridOverride::Counts(out))
    }

    /// Apply to every model of `hir`; returns whether anything changed. Unknown axis names are
    /// an error.
    pub fn apply(&self, hir: &mut Hir) -> Result<bool, String> {
        let mut changed = false;
        match self {
            GridOverride::Counts(counts) => {
                for (name, n) in counts {
                    let mut found = false;
                    for m in &mut hir.models {
                        if let Some(i) = m.model.state_index(name) {
                            found = true;
                            changed |= m.grid.axes[i].n != *n;
                            m.grid.axes[i].n = *n;
                        }
                    }
                    if !found {
                        let known: Vec<String> = hir
                            .models
                            .iter()
                            .flat_map(|m| m.model.states.iter().map(|s| s.name.clone()))
                            .collect::<std::collections::BTreeSet<_>>()
                            .into_iter()
                            .collect();
                        return Err(format!("no grid axis `{name}` (axes: {})", known.join(", ")));
                    }
                }
            }
            GridOverride::Scale(f) => {
                if !(f.is_finite() && *f > 0.0) {
                    return Err(format!("grid scale {f} must be a positive number"));
                }
                for m in &mut hir.models {
                    for a in &mut m.grid.axes {
                        let n = ((a.n as f64) * f).round().max(2.0) as usize;
                        changed |= n != a.n;
                        a.n = n;
                    }
                }
            }
        }
        Ok(changed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_overrides_parse_apply_and_reject_bad_input() {
        let o = GridOverride::parse_counts("x=11, y=9").expect("valid");
        assert_eq!(o, GridOverride::Counts(vec![("x".into(), 11), ("y".into(), 9)]));
        assert!(GridOverride::parse_counts("x").unwrap_err().contains("AXIS=N"));
        assert!(GridOverride::parse_counts("x=1").unwrap_err().contains("at least 2"));
        assert!(GridOverride::parse_counts("x=a").is_err());
        assert!(GridOverride::parse_counts("").is_err());
        let mut hir = crate::tlt::testing::reference_hir();
        assert_eq!(o.apply(&mut hir), Ok(true));
        assert_eq!(hir.models[0].grid.shape(), vec![11, 9, 31, 7, 11]);
        assert_eq!(o.apply(&mut hir), Ok(false), "already that size");
        let e = GridOverride::Counts(vec![("q".into(), 3)]).apply(&mut hir).unwrap_err();
        assert!(e.contains("no grid axis `q`") && e.contains("theta"), "{e}");
        assert_eq!(GridOverride::Scale(0.5).apply(&mut hir), Ok(true));
        assert_eq!(hir.models[0].grid.shape(), vec![6, 5, 16, 4, 6]);
        assert!(GridOverride::Scale(-1.0).apply(&mut hir).is_err());
    }
}
