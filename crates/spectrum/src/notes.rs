//! What was done to a shape on the way to its spectrum, in words: the messages a command prints
//! on stderr (`warning: PATH: ...`, `note: PATH: ...`) and a binding shows as warnings.

use crate::laplacian::BoundaryCondition;
use crate::mesh::CleanReport;
use crate::pipeline::Computed;
use crate::pointcloud::CloudReport;

/// A message on stderr about one input: a `warning` where the result may not be what was asked
/// for (points left out, eigenvalues missing, decimation stopped short), a `note` for repairs
/// (asked for or routine: dropped faces, split vertices) and advice (holes under Dirichlet).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Note {
    /// True for a warning (the result may not be what was asked for), false for a note.
    pub warning: bool,
    pub text: String,
}

impl Note {
    pub fn warning(text: String) -> Self {
        Note {
            warning: true,
            text,
        }
    }

    pub fn note(text: String) -> Self {
        Note {
            warning: false,
            text,
        }
    }

    /// `warning: PATH: text` or `note: PATH: text`.
    pub fn line(&self, path: &str) -> String {
        let level = if self.warning { "warning" } else { "note" };
        format!("{level}: {path}: {}", self.text)
    }
}

impl Computed {
    /// What cleaning repaired, decimated or left out, and small holes or few boundary points that
    /// carry a Dirichlet condition, one message each.
    pub fn notes(&self) -> Vec<Note> {
        let r = &self.report;
        let mut out = cleaning_notes(&r.cleaning, r.points.as_ref(), r.isolated_points);
        let s = &self.spectrum;
        if s.recipe.bc != BoundaryCondition::Dirichlet || s.eigenvalues.len() < 2 {
            return out;
        }
        let (l1, l2) = (s.eigenvalues[0], s.eigenvalues[1]);
        let lift = format!("λ1 = {} ({:.0} % of λ2)", significant(l1), 100.0 * l1 / l2);
        if let Some((h, ratio)) = r.holes.and_then(|h| Some((h, h.fill_ratio()?))) {
            let closed = if h.small == h.loops {
                "; a closed surface has λ1 = 0"
            } else {
                ""
            };
            let which = match (h.small, h.loops) {
                (1, 1) => "its boundary loop is small against the shape (a hole, not a cut: \
                           perimeter"
                    .to_string(),
                (1, n) => format!(
                    "1 of its {n} boundary loops is small against the shape (a hole, not a cut: \
                     perimeter"
                ),
                (m, n) => format!(
                    "{m} of its {n} boundary loops are small against the shape (holes, not \
                     cuts: perimeters up to"
                ),
            };
            out.push(Note::note(format!(
                "{which} {} √area) and the Dirichlet condition on it lifts the spectrum: \
                 {lift}{closed}. If it is a hole in the surface, --fill-holes {ratio} closes it",
                significant_short(h.largest_small),
            )));
        }
        if r.points.is_some() {
            let n = s.vertices as f64;
            let b = s.boundary_vertices;
            // A cut's rim has several √n points (a disk's: 3.5 √n); far fewer are sampling gaps.
            if b > 0 && (b as f64) < 0.5 * n.sqrt() {
                out.push(Note::note(format!(
                    "{b} of its {} points were detected as boundary and carry the Dirichlet \
                     condition: {lift}. If the surface is closed they are gaps in the sampling: \
                     --bc neumann leaves them free, or give the mesh",
                    s.vertices
                )));
            }
        }
        out
    }
}

/// `x` to two significant digits, for ratios in messages.
fn significant_short(x: f64) -> String {
    format!("{:.2}", x)
        .trim_end_matches('0')
        .trim_end_matches('.')
        .to_string()
}

/// The messages on a mesh's cleaning or a cloud's, for stderr. Triangulating polygons, welding
/// split corners (STL, glTF) and dropping unused vertices are routine and not noted.
fn cleaning_notes(
    c: &CleanReport,
    points: Option<&CloudReport>,
    isolated_points: Option<usize>,
) -> Vec<Note> {
    let mut out = Vec::new();
    // Repairs no one asked for that change no area: a note each, with what they mean.
    if c.degenerate_faces + c.duplicate_faces > 0 {
        out.push(Note::note(format!(
            "{} faces with a repeated vertex or no area and {} duplicate faces dropped (no area \
             is lost; where a dropped face joined others, its edges are now boundary, counted \
             with the boundary vertices)",
            c.degenerate_faces, c.duplicate_faces
        )));
    }
    if c.split_vertices > 0 {
        out.push(Note::note(format!(
            "{} non-manifold vertices split (one copy per fan of faces: surfaces that touched \
             at a point only are apart there, which can make two components of one; \
             --laplacian tufted keeps them joined)",
            c.split_vertices
        )));
    }
    // Repairs asked for: notes.
    if c.dropped_components > 0 {
        out.push(Note::note(format!(
            "--min-component dropped {} small components ({} faces)",
            c.dropped_components, c.dropped_component_faces
        )));
    }
    if c.filled_holes > 0 {
        out.push(Note::note(format!(
            "--fill-holes filled {} holes ({} faces added)",
            c.filled_holes, c.hole_faces
        )));
    }
    if c.simplified_vertices > 0 {
        out.push(Note::note(format!(
            "decimated by --simplify: {} vertices removed",
            c.simplified_vertices
        )));
    }
    if c.simplify_stopped {
        out.push(Note::warning(
            "--simplify stopped short of its target: every further decimation pass would have \
             changed the topology (opened the surface, split or joined components) or removed \
             almost nothing, so the mesh is decimated only this far"
                .to_string(),
        ));
    }
    if let Some(p) = points {
        if p.non_finite_points > 0 {
            out.push(Note::warning(format!(
                "{} points with a non-finite coordinate dropped: the spectrum is that of the \
                 others",
                p.non_finite_points
            )));
        }
        if p.duplicate_points > 0 {
            out.push(Note::note(format!(
                "{} repeated points merged (no change to the surface)",
                p.duplicate_points
            )));
        }
        if p.thinned_points > 0 {
            out.push(Note::note(format!(
                "{} points dropped by --simplify",
                p.thinned_points
            )));
        }
    }
    if let Some(n) = isolated_points.filter(|&n| n > 0) {
        out.push(Note::warning(format!(
            "{n} points are in no local triangle and were left out (a sparse or flat \
             neighbourhood: more --neighbors may take them in)"
        )));
    }
    out
}

/// `x` to seven significant digits, for text output (JSON keeps every digit): fixed-point from
/// 1e-3 to 1e7 (`3.057320`, `61.70994`, `1999992`), scientific outside (`1.999992e12`,
/// `-1.184238e-15`), so that a mesh in millimetres or in kilometres reads as well as one in metres.
pub fn significant(x: f64) -> String {
    const DIGITS: i32 = 7;
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let magnitude = x.abs().log10().floor() as i32;
    if (-3..7).contains(&magnitude) {
        let decimals = (DIGITS - 1 - magnitude).max(0) as usize;
        let fixed = format!("{x:.decimals$}");
        // Rounding may carry into a new digit (9.9999996 → 10.000000): one decimal fewer.
        let carried = fixed
            .parse::<f64>()
            .is_ok_and(|r| r.abs() >= 10f64.powi(magnitude + 1));
        if carried && decimals > 0 {
            return format!("{x:.0$}", decimals - 1);
        }
        fixed
    } else {
        format!("{x:.0$e}", (DIGITS - 1) as usize)
    }
}

#[cfg(test)]
mod tests {
    use crate::eigen::SolverStats;
    use crate::laplacian::{BoundaryCondition, LaplacianKind};
    use crate::pipeline::{Computed, Report};
    use crate::pointcloud::CloudReport;
    use crate::spectrum::{Recipe, Spectrum};

    /// A computed point cloud's result: `boundary` of `points` points detected as boundary.
    fn cloud(points: usize, boundary: usize, bc: BoundaryCondition) -> Computed {
        Computed {
            spectrum: Spectrum {
                eigenvalues: vec![0.93, 2.9, 2.95],
                recipe: Recipe {
                    bc,
                    laplacian: LaplacianKind::PointCloud,
                    ..Recipe::default()
                },
                vertices: points,
                faces: 0,
                area: 1.8,
                boundary_vertices: boundary,
                components: 1,
                solver: SolverStats::default(),
            },
            vectors: None,
            report: Report {
                neighbors: Some(30),
                mollify: Some(1e-5),
                points: Some(CloudReport::default()),
                isolated_points: Some(0),
                ..Report::default()
            },
        }
    }

    #[test]
    fn a_cloud_with_a_few_boundary_points_gets_a_note() {
        // A closed body's 6,890 vertices as a cloud, 23 of them detected as boundary.
        let notes = cloud(6890, 23, BoundaryCondition::Dirichlet).notes();
        assert_eq!(notes.len(), 1);
        let n = &notes[0];
        assert!(!n.warning, "a note");
        assert!(
            n.text.contains("23 of its 6890 points")
                && n.text.contains("λ1 = 0.9300000")
                && n.text.contains("--bc neumann"),
            "{}",
            n.text
        );
        // A partial view's rim (several √n points), or Neumann: nothing to say.
        assert!(cloud(6890, 300, BoundaryCondition::Dirichlet)
            .notes()
            .is_empty());
        assert!(cloud(6890, 23, BoundaryCondition::Neumann)
            .notes()
            .is_empty());
    }
}
