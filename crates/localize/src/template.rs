//! The template body a localization model predicts on: vertices (metres), triangles, the
//! left/right mirror map, and the lumped vertex areas that weigh every area fraction.

/// A triangle mesh with its mirror map.
#[derive(Debug, Clone)]
pub struct Template {
    pub vertices: Vec<[f32; 3]>,
    pub faces: Vec<[u32; 3]>,
    /// `vertex_mirror[v]`: the vertex at v's mirrored position (left ↔ right).
    pub vertex_mirror: Vec<u32>,
    /// Lumped mass: a third of the area of every incident triangle, m².
    pub vertex_area: Vec<f64>,
}

impl Template {
    /// Builds the template and its vertex areas; indices must be in range (checked by the loader).
    pub fn new(vertices: Vec<[f32; 3]>, faces: Vec<[u32; 3]>, vertex_mirror: Vec<u32>) -> Self {
        let mut vertex_area = vec![0.0f64; vertices.len()];
        for f in &faces {
            let corners = f.map(|i| vertices[i as usize].map(f64::from));
            let third = spectrum::mesh::triangle_area(&corners, &[0, 1, 2]) / 3.0;
            for &i in f {
                vertex_area[i as usize] += third;
            }
        }
        Self {
            vertices,
            faces,
            vertex_mirror,
            vertex_area,
        }
    }

    pub fn area(&self) -> f64 {
        self.vertex_area.iter().sum()
    }

    /// The area fraction of the vertices whose probability is at least 0.5.
    pub fn covered_fraction(&self, probabilities: &[f32]) -> f64 {
        let covered: f64 = probabilities
            .iter()
            .zip(&self.vertex_area)
            .filter(|(p, _)| **p >= 0.5)
            .map(|(_, a)| a)
            .sum();
        covered / self.area()
    }

    /// The expected IoU of the mask (probability ≥ 0.5) with the true region, were each vertex in
    /// it with its probability p: E|M ∩ R| / E|M ∪ R| = Σ_M p·a / (Σ_M a + Σ_{not M} p·a),
    /// area-weighted (1 for an empty mask of an empty region). A one-number confidence: 1 when
    /// every probability is 0 or 1, lower the more of them sit near 0.5; how well it tracks the
    /// measured IoU is in the localization report (`python_train/RESULTS.md`).
    pub fn confidence(&self, probabilities: &[f32]) -> f64 {
        let (mut inter, mut union) = (0.0, 0.0);
        for (&p, &a) in probabilities.iter().zip(&self.vertex_area) {
            let p = f64::from(p);
            if p >= 0.5 {
                inter += p * a;
                union += a;
            } else {
                union += p * a;
            }
        }
        if union > 0.0 {
            inter / union
        } else {
            1.0
        }
    }

    /// The mask mirrored left ↔ right: `out[v] = probabilities[mirror[v]]` (a spectrum cannot tell
    /// a region from its mirror image, so both are equally valid answers).
    pub fn mirrored(&self, probabilities: &[f32]) -> Vec<f32> {
        self.vertex_mirror
            .iter()
            .map(|&m| probabilities[m as usize])
            .collect()
    }
}
