//! One spectrum as a file holds it: the JSON record `specunion spectrum --format json` writes and
//! every command that takes a spectrum file reads, one type for both directions, so a renamed
//! field cannot break the reader without breaking the writer.
//!
//! Reading is lenient where older or hand-written files are: only `k`, `bc`, `mass` and
//! `eigenvalues` are required (`laplacian` defaults to cotan, counts the reader does not need to
//! absent or 0).

use serde::{Deserialize, Serialize};

use crate::eigen::SolverStats;
use crate::laplacian::{BoundaryCondition, LaplacianKind};
use crate::mass::MassKind;
use crate::mesh::CleanReport;
use crate::pipeline::Computed;
use crate::pointcloud::CloudReport;
use crate::spectrum::Recipe;

/// One input's spectrum and what made it, as written in JSON.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpectrumRecord {
    /// The input as given (a file path, or a binding's label).
    #[serde(default)]
    pub path: String,
    pub k: usize,
    pub bc: BoundaryCondition,
    pub mass: MassKind,
    /// Absent in files written before point clouds existed: cotan.
    #[serde(default)]
    pub laplacian: LaplacianKind,
    /// Point clouds: neighbours used per point.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub neighbors: Option<usize>,
    /// Tufted and point-cloud Laplacians: the relative mollification factor.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mollify: Option<f64>,
    /// Point clouds: what cleaning the points removed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub points: Option<CloudReport>,
    /// Point clouds: points in no local triangle (no unknown).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub isolated_points: Option<usize>,
    /// Vertices (a cloud's points) after cleaning; always written.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vertices: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub faces: Option<usize>,
    /// Surface area, file units²; always written.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub area: Option<f64>,
    #[serde(default)]
    pub boundary_vertices: usize,
    #[serde(default)]
    pub components: usize,
    /// Ascending, (file units)⁻².
    pub eigenvalues: Vec<f64>,
    /// Fewer unknowns than k: every eigenvalue that exists is given.
    #[serde(default)]
    pub truncated: bool,
    #[serde(default)]
    pub cleaning: CleanReport,
    #[serde(default)]
    pub solver: SolverStats,
    /// Wall-clock seconds from reading the input to the spectrum.
    #[serde(default)]
    pub seconds: f64,
}

impl SpectrumRecord {
    /// The record of `computed`, the spectrum of `path`, which took `seconds`.
    pub fn new(path: String, computed: &Computed, seconds: f64) -> Self {
        let (s, r) = (&computed.spectrum, &computed.report);
        Self {
            path,
            k: s.recipe.k,
            bc: s.recipe.bc,
            mass: s.recipe.mass,
            laplacian: s.recipe.laplacian,
            neighbors: r.neighbors,
            mollify: r.mollify,
            points: r.points,
            isolated_points: r.isolated_points,
            vertices: Some(s.vertices),
            faces: Some(s.faces),
            area: Some(s.area),
            boundary_vertices: s.boundary_vertices,
            components: s.components,
            eigenvalues: s.eigenvalues.clone(),
            truncated: s.is_truncated(),
            cleaning: r.cleaning.clone(),
            solver: s.solver,
            seconds,
        }
    }

    /// The recipe the eigenvalues were computed by.
    pub fn recipe(&self) -> Recipe {
        Recipe {
            k: self.k,
            bc: self.bc,
            mass: self.mass,
            laplacian: self.laplacian,
        }
    }
}

/// One input's failure, as written in JSON beside the records of the inputs that worked.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FailureRecord {
    pub path: String,
    /// The problem, without the path (its own field).
    pub error: String,
}
