//! `--plot FILE.svg|.png`: spectra drawn against their index, for `spectrum`, `union` and `chain`.
//!
//! By default each eigenvalue is drawn Weyl-normalized, λᵢ·A / (4πi): Weyl's law λᵢ ≈ 4πi / A makes
//! every surface's curve tend to 1, so spectra of shapes of any size share one axis and a curve's
//! departure from 1 is its boundary (a Dirichlet spectrum lies above: the √i term) and shape. The
//! area A is each input's own (its mesh's, or Weyl's estimate from its spectrum when unknown); a
//! union, its interval and its true spectrum share one A (the true shape's area when known, else
//! the parts' total, an upper bound of the union's), so that prediction and truth are comparable.
//! `--plot-scale raw` draws λᵢ in (file units)⁻² instead.

use std::path::Path;

use anyhow::{bail, Context, Result};
use clap::ValueEnum;
use plotters::coord::Shift;
use plotters::prelude::*;

/// The plots' one font, embedded so that text looks the same on every machine (`assets/`).
const FONT: &[u8] = include_bytes!("../assets/DejaVuSans-subset.ttf");

/// Pixels of a plot.
const SIZE: (u32, u32) = (900, 560);

/// How eigenvalues are drawn.
#[derive(Clone, Copy, PartialEq, Eq, Debug, ValueEnum)]
pub enum PlotScale {
    /// λᵢ·A / (4πi): 1 for Weyl's law.
    Weyl,
    /// λᵢ, (file units)⁻².
    Raw,
}

/// What a curve is, which sets how it is drawn.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Role {
    /// An input: thin, one colour each.
    Input,
    /// The result (a union or chain): thick red, with its 90 % interval shaded when it has one.
    Result,
    /// The true spectrum: black dots.
    Truth,
}

/// One spectrum to draw.
#[derive(Clone, Debug)]
pub struct Curve {
    pub label: String,
    pub eigenvalues: Vec<f64>,
    /// The area its Weyl normalization divides by (file units²); None: its own Weyl estimate.
    pub area: Option<f64>,
    pub role: Role,
    /// λ̂ᵢ·exp(∓hᵢ): the result's 90 % interval.
    pub band: Option<(Vec<f64>, Vec<f64>)>,
}

impl Curve {
    pub fn new(
        label: impl Into<String>,
        eigenvalues: &[f64],
        area: Option<f64>,
        role: Role,
    ) -> Self {
        Self {
            label: label.into(),
            eigenvalues: eigenvalues.to_vec(),
            area,
            role,
            band: None,
        }
    }
}

/// `values` as drawn: Weyl-normalized by `area` (or their own estimate), or raw.
fn scaled(values: &[f64], area: Option<f64>, scale: PlotScale, own: &[f64]) -> Vec<(f64, f64)> {
    let factor = match scale {
        PlotScale::Raw => None,
        PlotScale::Weyl => area.filter(|a| *a > 0.0).or_else(|| union::weyl_area(own)),
    };
    values
        .iter()
        .enumerate()
        .map(|(i, &l)| {
            let n = (i + 1) as f64;
            let y = match factor {
                Some(a) => l * a / (4.0 * std::f64::consts::PI * n),
                None => l,
            };
            (n, y)
        })
        .collect()
}

/// Refuses a plot path that is neither .svg nor .png before any work is done.
pub fn check_path(path: &Path) -> Result<()> {
    match extension(path).as_deref() {
        Some("svg") | Some("png") => Ok(()),
        _ => crate::usage!("--plot {}: give a .svg or .png file", path.display()),
    }
}

fn extension(path: &Path) -> Option<String> {
    path.extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
}

/// Draws `curves` under `title` into `path` (.svg or .png, by the extension; a PNG is the SVG
/// rendered at 1.5×).
pub fn write(path: &Path, title: &str, curves: &[Curve], scale: PlotScale) -> Result<()> {
    // Registering the same font again is harmless; a font that fails to parse is a build error.
    let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    let mut svg = String::new();
    draw(
        SVGBackend::with_string(&mut svg, SIZE).into_drawing_area(),
        title,
        curves,
        scale,
    )
    .with_context(|| format!("{}: cannot draw the plot", path.display()))?;
    let bytes = match extension(path).as_deref() {
        Some("svg") => svg.into_bytes(),
        Some("png") => {
            png_of(&svg).with_context(|| format!("{}: cannot render", path.display()))?
        }
        _ => bail!("--plot {}: give a .svg or .png file", path.display()),
    };
    std::fs::write(path, bytes).with_context(|| format!("{}: cannot write", path.display()))
}

/// The PNG of an SVG drawn by [`draw`], its text in the embedded font.
fn png_of(svg: &str) -> Result<Vec<u8>> {
    use resvg::{tiny_skia, usvg};
    const ZOOM: f32 = 1.5;
    let mut options = usvg::Options::default();
    options.fontdb_mut().load_font_data(FONT.to_vec());
    options.fontdb_mut().set_sans_serif_family("DejaVu Sans");
    options.font_family = "DejaVu Sans".into();
    let tree = usvg::Tree::from_str(svg, &options)?;
    let size = tree
        .size()
        .to_int_size()
        .scale_by(ZOOM)
        .context("an empty plot")?;
    let mut pixmap =
        tiny_skia::Pixmap::new(size.width(), size.height()).context("a plot too large")?;
    resvg::render(
        &tree,
        tiny_skia::Transform::from_scale(ZOOM, ZOOM),
        &mut pixmap.as_mut(),
    );
    Ok(pixmap.encode_png()?)
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    curves: &[Curve],
    scale: PlotScale,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let points: Vec<Vec<(f64, f64)>> = curves
        .iter()
        .map(|c| scaled(&c.eigenvalues, c.area, scale, &c.eigenvalues))
        .collect();
    let bands: Vec<Option<(Vec<(f64, f64)>, Vec<(f64, f64)>)>> = curves
        .iter()
        .map(|c| {
            c.band.as_ref().map(|(lo, hi)| {
                (
                    scaled(lo, c.area, scale, &c.eigenvalues),
                    scaled(hi, c.area, scale, &c.eigenvalues),
                )
            })
        })
        .collect();
    let ys = points
        .iter()
        .flatten()
        .chain(
            bands
                .iter()
                .flatten()
                .flat_map(|(lo, hi)| lo.iter().chain(hi)),
        )
        .map(|p| p.1)
        .filter(|y| y.is_finite());
    let (low, high) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
        (a.min(y), b.max(y))
    });
    if !low.is_finite() {
        bail!("nothing to draw: no finite eigenvalue");
    }
    let pad = 0.05 * (high - low).max(1e-12 * high.abs().max(1.0));
    let (low, high) = match scale {
        PlotScale::Weyl => ((low - pad).min(0.0), high + pad),
        PlotScale::Raw => (low - pad, high + pad),
    };
    let k = points.iter().map(Vec::len).max().unwrap_or(1).max(2) as f64;

    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(14)
        .x_label_area_size(40)
        .y_label_area_size(64)
        .build_cartesian_2d(0.5..k + 0.5, low..high)?;
    chart
        .configure_mesh()
        .x_labels((k as usize).min(20))
        .x_label_formatter(&|x| format!("{x:.0}"))
        .x_desc("eigenvalue index i")
        .y_desc(match scale {
            PlotScale::Weyl => "λᵢ·A / (4πi)",
            PlotScale::Raw => "λᵢ (file units⁻²)",
        })
        .label_style(("sans-serif", 14))
        .light_line_style(WHITE.mix(0.0))
        .draw()?;
    if scale == PlotScale::Weyl {
        chart.draw_series(LineSeries::new(
            [(0.5, 1.0), (k + 0.5, 1.0)],
            BLACK.mix(0.3).stroke_width(1),
        ))?;
    }
    let mut input = 0;
    for ((curve, pts), band) in curves.iter().zip(&points).zip(&bands) {
        match curve.role {
            Role::Input => {
                let colour = Palette99::pick(input).mix(0.9);
                input += 1;
                chart
                    .draw_series(LineSeries::new(pts.iter().copied(), colour.stroke_width(2)))?
                    .label(curve.label.clone())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2))
                    });
                chart.draw_series(pts.iter().map(|&p| Circle::new(p, 2, colour.filled())))?;
            }
            Role::Result => {
                if let Some((lo, hi)) = band {
                    let polygon: Vec<(f64, f64)> =
                        lo.iter().copied().chain(hi.iter().rev().copied()).collect();
                    chart
                        .draw_series(std::iter::once(Polygon::new(polygon, RED.mix(0.15))))?
                        .label("90 % interval")
                        .legend(|(x, y)| {
                            Rectangle::new([(x, y - 5), (x + 18, y + 5)], RED.mix(0.15).filled())
                        });
                }
                chart
                    .draw_series(LineSeries::new(pts.iter().copied(), RED.stroke_width(3)))?
                    .label(curve.label.clone())
                    .legend(|(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], RED.stroke_width(3))
                    });
            }
            Role::Truth => {
                chart
                    .draw_series(pts.iter().map(|&p| Circle::new(p, 4, BLACK.filled())))?
                    .label(curve.label.clone())
                    .legend(|(x, y)| Circle::new((x + 9, y), 4, BLACK.filled()));
            }
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font(("sans-serif", 13))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .draw()?;
    root.present()?;
    Ok(())
}

/// The curves of a union or chain: its inputs, the result `label` (with its 90 % interval when it
/// has one), and the true spectrum of `truth` (a mesh or spectrum JSON, read by [`load_truth`])
/// when given; the result and the truth normalized by one area, the truth's when known, else the
/// inputs' total.
pub fn union_curves(
    inputs: &[pipeline::InputRecord],
    label: &str,
    eigenvalues: &[f64],
    interval: Option<&union::Interval>,
    truth: Option<&Path>,
    model: &union::UnionModel,
    options: &pipeline::PartOptions,
) -> Result<Vec<Curve>> {
    let truth = truth.map(|t| load_truth(t, model, options)).transpose()?;
    let truth = truth.as_ref();
    let mut curves: Vec<Curve> = inputs
        .iter()
        .map(|r| Curve::new(r.path.clone(), &r.eigenvalues, r.area, Role::Input))
        .collect();
    let total: Option<f64> = inputs.iter().map(|r| r.area).sum();
    let area = truth.and_then(|(_, r)| r.area).or(total);
    let mut result = Curve::new(label, eigenvalues, area, Role::Result);
    result.band = interval.map(|x| {
        let r = x.record(eigenvalues);
        (r.lower, r.upper)
    });
    curves.push(result);
    if let Some((t, r)) = truth {
        let off = percent_off(eigenvalues, &t.eigenvalues)
            .map(|p| format!(" (the result is {p:.1} % off)"))
            .unwrap_or_default();
        curves.push(Curve::new(
            format!("truth: {}{off}", r.path),
            &t.eigenvalues,
            area,
            Role::Truth,
        ));
    }
    Ok(curves)
}

/// The true union for `--truth`: a mesh (its spectrum by `model`'s recipe) or a spectrum JSON
/// file, taken to the model's k.
pub fn load_truth(
    path: &Path,
    model: &union::UnionModel,
    options: &pipeline::PartOptions,
) -> Result<pipeline::parts::Part> {
    let (spectrum, record) = pipeline::parts::load(path, &model.contract().recipe, options)?;
    Ok((model.conform(spectrum), record))
}

/// The mean relative error of `predicted` against `truth` over the eigenvalues both have, in
/// percent, for the truth's legend; a true eigenvalue that is 0 within the solver's accuracy (a
/// closed surface's λ1, [`spectrum::zero_level`]) has no relative error and is left out.
pub fn percent_off(predicted: &[f64], truth: &[f64]) -> Option<f64> {
    let zero = spectrum::zero_level(truth, None);
    let pairs: Vec<(f64, f64)> = predicted
        .iter()
        .zip(truth)
        .filter(|(_, t)| t.abs() > zero)
        .map(|(&p, &t)| (p, t))
        .collect();
    (!pairs.is_empty()).then(|| {
        100.0 * pairs.iter().map(|(p, t)| ((p - t) / t).abs()).sum::<f64>() / pairs.len() as f64
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weyls_law_draws_at_one_and_raw_keeps_the_values() {
        // λᵢ = 4πi / A exactly: every normalized value is 1.
        let area = 2.5;
        let l: Vec<f64> = (1..=20)
            .map(|i| 4.0 * std::f64::consts::PI * i as f64 / area)
            .collect();
        for (_, y) in scaled(&l, Some(area), PlotScale::Weyl, &l) {
            assert!((y - 1.0).abs() < 1e-12, "{y}");
        }
        for (_, y) in scaled(&l, None, PlotScale::Weyl, &l) {
            assert!((y - 1.0).abs() < 1e-12, "its own estimate: {y}");
        }
        let raw = scaled(&l, Some(area), PlotScale::Raw, &l);
        assert_eq!(raw[4], (5.0, l[4]));
        assert_eq!(percent_off(&[1.1, 2.0], &[1.0, 2.0]).unwrap().round(), 5.0);
        // A closed surface's λ1 = 0 (to rounding) is left out, not divided by.
        assert_eq!(
            percent_off(&[0.5, 2.2], &[1e-15, 2.0]).unwrap().round(),
            10.0
        );
    }

    #[test]
    fn both_formats_are_written() {
        let dir = std::env::temp_dir().join(format!("specunion-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let l: Vec<f64> = (1..=20)
            .map(|i| i as f64 * (1.0 + 0.2 / i as f64))
            .collect();
        let mut result = Curve::new("U(a, b)", &l, Some(12.0), Role::Result);
        result.band = Some((
            l.iter().map(|x| x * 0.9).collect(),
            l.iter().map(|x| x * 1.1).collect(),
        ));
        let curves = [
            Curve::new("a", &l, None, Role::Input),
            result,
            Curve::new("truth", &l, Some(12.0), Role::Truth),
        ];
        for name in ["p.svg", "p.png"] {
            let path = dir.join(name);
            write(&path, "a ∪ b", &curves, PlotScale::Weyl).unwrap();
            let bytes = std::fs::read(&path).unwrap();
            assert!(bytes.len() > 1000, "{name}: {} bytes", bytes.len());
        }
        let svg = std::fs::read_to_string(dir.join("p.svg")).unwrap();
        assert!(
            svg.contains("U(a, b)") && svg.contains("90 % interval"),
            "{svg}"
        );
        assert!(check_path(&dir.join("p.pdf")).is_err());
    }
}
