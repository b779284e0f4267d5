//! A query searched as its user means it ([`ShapeIndex::search_adapted`]): against another
//! discretization of the same operator when the index holds none of the query's own (a point-cloud
//! query against meshes), and without the scale when the query is plainly in other units (a scan
//! in millimetres against an index in metres: eigenvalues 10⁶× apart, [`scale_ratio`]).

use spectrum::LaplacianKind;

use crate::db::{Query, SearchResult, ShapeIndex};
use crate::error::IndexError;
use crate::signature::{same_units, scale_ratio, Signature};

/// What [`ShapeIndex::search_adapted`] found, and how.
#[derive(Debug, Clone, PartialEq)]
pub struct Adapted {
    pub found: SearchResult,
    /// The Laplacian of the rows searched: the query's own, or another one when the index held
    /// no row of it (the same boundary condition, mass and k).
    pub laplacian: LaplacianKind,
    /// With `units_free`: the query's [`scale_ratio`] to its best match under `query.signature`
    /// when it was beyond [`crate::UNITS_FACTOR`] either way, so that the answer is the
    /// [`Signature::Log`] search's; `None` otherwise.
    pub rescaled: Option<f64>,
}

impl ShapeIndex {
    /// [`ShapeIndex::search`], adapted twice. When the index holds no row of `query`'s Laplacian
    /// ([`IndexError::NothingComparable`]), the first other one of [`LaplacianKind::ALL`] it holds
    /// rows of. Then, with `units_free`, when the query's eigenvalues are more than
    /// [`crate::UNITS_FACTOR`] above or below its best match's (other units), the search is
    /// repeated with the scale-free [`Signature::Log`]. Cost: at most one search per Laplacian,
    /// and one more.
    pub fn search_adapted(
        &mut self,
        query: &Query,
        top: usize,
        units_free: bool,
    ) -> Result<Adapted, IndexError> {
        let own = query.recipe.laplacian;
        let (laplacian, found) = match self.search(query, top) {
            Err(first @ IndexError::NothingComparable { .. }) => LaplacianKind::ALL
                .into_iter()
                .filter(|&l| l != own)
                .find_map(|l| match self.search(&with_laplacian(query, l), top) {
                    Err(IndexError::NothingComparable { .. }) => None,
                    found => Some((l, found)),
                })
                .ok_or(first)?,
            found => (own, found),
        };
        let found = found?;
        let n = query.eigenvalues.len();
        let ratio = found
            .matches
            .first()
            .and_then(|best| scale_ratio(query.eigenvalues, &best.shape.data.eigenvalues, n));
        let Some(ratio) = ratio.filter(|&r| units_free && !same_units(r)) else {
            return Ok(Adapted {
                found,
                laplacian,
                rescaled: None,
            });
        };
        let log = Query {
            signature: Signature::Log,
            ..with_laplacian(query, laplacian)
        };
        Ok(Adapted {
            found: self.search(&log, top)?,
            laplacian,
            rescaled: Some(ratio),
        })
    }
}

/// `query` against the rows of `laplacian`.
fn with_laplacian<'a>(query: &Query<'a>, laplacian: LaplacianKind) -> Query<'a> {
    Query {
        recipe: spectrum::Recipe {
            laplacian,
            ..query.recipe
        },
        ..*query
    }
}

#[cfg(test)]
mod tests {
    use spectrum::Recipe;

    use super::*;
    use crate::db::ShapeData;

    /// An index of three meshes (cotan) of areas 1, 2 and 3, with Weyl-like spectra.
    fn index(name: &str) -> ShapeIndex {
        let path =
            std::env::temp_dir().join(format!("retrieve-adapt-{}-{name}", std::process::id()));
        for suffix in ["", "-wal", "-shm"] {
            let _ = std::fs::remove_file(format!("{}{suffix}", path.display()));
        }
        let mut index = ShapeIndex::create(&path).unwrap();
        for i in 1..=3 {
            let area = i as f64;
            index
                .add(&ShapeData {
                    path: format!("/shapes/{i}.ply"),
                    label: None,
                    content_hash: crate::content_hash(format!("shape {i}").as_bytes()),
                    recipe: Recipe::default(),
                    weld: true,
                    vertices: 1000,
                    faces: 1996,
                    area,
                    boundary_vertices: 0,
                    components: 1,
                    eigenvalues: weyl(area),
                })
                .unwrap();
        }
        index
    }

    /// 4πn / area, n = 0..20, shaped a little so that shapes differ by more than their scale.
    fn weyl(area: f64) -> Vec<f64> {
        (0..20)
            .map(|n| 4.0 * std::f64::consts::PI * n as f64 / area * (1.0 + 0.01 * n as f64 * area))
            .collect()
    }

    #[test]
    fn another_discretization_and_other_units_are_searched_as_meant() {
        let mut index = index("units.db");
        let second = weyl(2.0);
        let cloud = Query {
            eigenvalues: &second,
            recipe: Recipe {
                laplacian: LaplacianKind::PointCloud,
                ..Recipe::default()
            },
            area: None,
            signature: Signature::Relative,
            weights: None,
        };
        let a = index.search_adapted(&cloud, 3, true).unwrap();
        assert_eq!(a.laplacian, LaplacianKind::Cotan);
        assert_eq!(a.rescaled, None);
        assert_eq!(a.found.signature, Signature::Relative);
        assert_eq!(a.found.matches[0].shape.data.path, "/shapes/2.ply");
        // The same shape in millimetres: its eigenvalues 10⁻⁶× the metre rows'.
        let millimetres: Vec<f64> = second.iter().map(|l| l * 1e-6).collect();
        let mm = Query {
            eigenvalues: &millimetres,
            ..cloud
        };
        let a = index.search_adapted(&mm, 3, true).unwrap();
        let ratio = a.rescaled.unwrap();
        assert!(ratio < 1e-5, "{ratio}");
        assert_eq!(a.found.signature, Signature::Log);
        assert_eq!(a.found.matches[0].shape.data.path, "/shapes/2.ply");
        let kept = index.search_adapted(&mm, 3, false).unwrap();
        assert_eq!(
            (kept.rescaled, kept.found.signature),
            (None, Signature::Relative)
        );
        // No row of any Laplacian with this boundary condition: the first error.
        let neumann = Query {
            recipe: Recipe {
                bc: spectrum::BoundaryCondition::Neumann,
                ..Recipe::default()
            },
            ..cloud
        };
        assert!(matches!(
            index.search_adapted(&neumann, 3, true),
            Err(IndexError::NothingComparable { .. })
        ));
    }
}
