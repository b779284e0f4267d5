//! Flags more than one command takes, and what they turn into for the library.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, ValueEnum};
use pipeline::{ModelChoice, Route};
use spectrum::{
    BoundaryCondition, LaplacianKind, MassKind, PointCloudOptions, Recipe, SpectrumOptions,
};

/// `--format` of the commands that write text or JSON.
#[derive(Clone, Copy, PartialEq, ValueEnum)]
pub enum Format {
    Text,
    Json,
}

/// The recipe flags that `spectrum` and `index add` share (k apart: their defaults differ).
#[derive(Args)]
pub struct RecipeArgs {
    /// Boundary condition on open boundaries.
    #[arg(long, value_enum, default_value_t = Bc::Dirichlet)]
    pub bc: Bc,
    /// Mass matrix.
    #[arg(long, value_enum, default_value_t = MassArg::Lumped)]
    pub mass: MassArg,
    /// Laplacian for meshes (tufted: non-manifold or badly shaped ones)
    ///
    /// Laplacian for meshes: cotan (linear FEM; needs a manifold mesh) or tufted (Sharp & Crane's
    /// robust Laplacian: non-manifold, degenerate or badly shaped meshes). Point clouds always use
    /// the point-cloud Laplacian.
    #[arg(long, value_enum, default_value_t = LaplacianArg::Cotan, verbatim_doc_comment)]
    pub laplacian: LaplacianArg,
    /// Treat every input as a point cloud: use a mesh file's vertices only.
    #[arg(long)]
    pub points: bool,
    /// Point clouds: neighbours per point for the local triangulations.
    #[arg(long, default_value_t = 30, value_parser = clap::value_parser!(u32).range(2..=1000))]
    pub neighbors: u32,
    /// Tufted and point-cloud Laplacians: mollification (× the mean edge length)
    ///
    /// Tufted and point-cloud Laplacians: intrinsic mollification, relative to the mean edge length.
    #[arg(long, default_value_t = 1e-5, verbatim_doc_comment)]
    pub mollify: f64,
}

impl RecipeArgs {
    /// The recipe of `k` eigenvalues these flags ask for, and how point clouds and tufted meshes
    /// are handled (cleaning and the solver at their defaults: the caller sets them); flags that
    /// contradict each other (or `--fill-holes` with `--laplacian tufted`, when `fill_holes`) are
    /// a usage error.
    pub fn plan(&self, k: usize, fill_holes: bool) -> Result<SpectrumOptions> {
        if !(self.mollify >= 0.0 && self.mollify < 1.0) {
            crate::usage!("--mollify must be in [0, 1), got {}", self.mollify);
        }
        let recipe = Recipe {
            k,
            bc: match self.bc {
                Bc::Dirichlet => BoundaryCondition::Dirichlet,
                Bc::Neumann => BoundaryCondition::Neumann,
            },
            mass: match self.mass {
                MassArg::Lumped => MassKind::Lumped,
                MassArg::Consistent => MassKind::Consistent,
            },
            laplacian: match self.laplacian {
                LaplacianArg::Cotan => LaplacianKind::Cotan,
                LaplacianArg::Tufted => LaplacianKind::Tufted,
            },
        };
        if recipe.mass == MassKind::Consistent
            && (self.points || recipe.laplacian == LaplacianKind::Tufted)
        {
            crate::usage!(
                "the tufted and point-cloud Laplacians have lumped mass only; drop --mass consistent"
            );
        }
        if fill_holes && recipe.laplacian == LaplacianKind::Tufted {
            crate::usage!(
                "--fill-holes needs a manifold boundary and fills for the cotangent Laplacian only; \
                 drop it or --laplacian tufted"
            );
        }
        Ok(SpectrumOptions {
            recipe,
            points: self.points,
            cloud: PointCloudOptions {
                neighbors: self.neighbors as usize,
                mollify: self.mollify,
                ..Default::default()
            },
            ..SpectrumOptions::default()
        })
    }
}

#[derive(Clone, Copy, ValueEnum)]
pub enum Bc {
    Dirichlet,
    Neumann,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum MassArg {
    Lumped,
    Consistent,
}

#[derive(Clone, Copy, PartialEq, ValueEnum)]
pub enum LaplacianArg {
    Cotan,
    Tufted,
}

/// Folding order of several parts (`chain`, `retrieve`, `localize`).
#[derive(Clone, Copy, PartialEq, ValueEnum)]
pub enum OrderArg {
    /// As given.
    Given,
    /// The largest part first (area from Weyl's law on its spectrum).
    Area,
}

impl From<OrderArg> for union::Order {
    fn from(o: OrderArg) -> Self {
        match o {
            OrderArg::Given => union::Order::Given,
            OrderArg::Area => union::Order::Area,
        }
    }
}

/// Which union model, and what runs it (`union`, `chain`, `retrieve`).
#[derive(Args)]
pub struct ModelArgs {
    /// An ONNX union model instead of the embedded one
    ///
    /// An ONNX union model instead of the embedded one (then no gate, unless --route gate or
    /// --whole-body-model asks for one).
    #[arg(long, value_name = "FILE", verbatim_doc_comment)]
    model: Option<PathBuf>,
    /// Which model predicts each union [default: by command and --model, see --help]
    ///
    /// Which model predicts each union: `gate` (the general model, and where its union is closed,
    /// λ1 < 0.1 λ2, i.e. the parts cover a whole body, the whole-body model), `general` (the general
    /// model for every union), `whole-body` (the whole-body model for every pair: the embedded one is
    /// a completion model, which predicts the complete body the parts came from, trained on parts
    /// covering at least 60 % of a body). Accuracy: python_train/RESULTS_world.md.
    /// Default: `gate` for union and chain, `whole-body` for retrieve (its database holds whole
    /// shapes), `general` with --model.
    #[arg(long, value_enum, value_name = "ROUTE", verbatim_doc_comment)]
    route: Option<RouteArg>,
    /// An ONNX whole-body model for the gate instead of the embedded one
    ///
    /// An ONNX whole-body model (exported from a `train.py --split complete_train` or
    /// `--closed-only true` run: metadata `unions` = `whole-body`) for the gate instead of the
    /// embedded one.
    #[arg(long, value_name = "FILE", verbatim_doc_comment)]
    whole_body_model: Option<PathBuf>,
    /// What runs the network
    ///
    /// What runs the network: the native forward pass on the file's weights, or tract on its
    /// ONNX graph (for files the native engine cannot read, and for checking). Both agree to
    /// 1e-5; their speeds: benches/RESULTS.md.
    #[arg(long, value_enum, default_value_t = EngineArg::Native, verbatim_doc_comment)]
    engine: EngineArg,
}

#[derive(Clone, Copy, PartialEq, Eq, Debug, ValueEnum)]
pub enum RouteArg {
    Gate,
    General,
    WholeBody,
}

impl From<RouteArg> for Route {
    fn from(r: RouteArg) -> Self {
        match r {
            RouteArg::Gate => Route::Gate,
            RouteArg::General => Route::General,
            RouteArg::WholeBody => Route::WholeBody,
        }
    }
}

impl ModelArgs {
    /// The models these flags ask for.
    pub fn choice(&self) -> ModelChoice {
        ModelChoice {
            model: self.model.clone(),
            route: self.route.map(Route::from),
            whole_body_model: self.whole_body_model.clone(),
            engine: self.engine.into(),
        }
    }

    /// The union model these flags ask for, by default on `default_route`; warns on stderr
    /// (unless `quiet`) when a model is a placeholder.
    pub fn load(&self, default_route: Route, quiet: bool) -> Result<union::UnionModel> {
        let model = pipeline::models::model(&self.choice(), default_route)?;
        warn_on_placeholders(&model, quiet);
        Ok(model)
    }

    /// The completion model for a query of several parts (None for one shape), warned about as
    /// [`ModelArgs::load`].
    pub fn completion(&self, inputs: &[PathBuf], quiet: bool) -> Result<Option<union::UnionModel>> {
        let model = pipeline::models::completion_model(inputs, &self.choice())?;
        if let Some(m) = &model {
            warn_on_placeholders(m, quiet);
        }
        Ok(model)
    }
}

/// Warns on stderr (unless `quiet`) for each of `model`'s networks that is a placeholder.
pub fn warn_on_placeholders(model: &union::UnionModel, quiet: bool) {
    if quiet {
        return;
    }
    for w in pipeline::models::placeholder_warnings(model) {
        eprintln!("warning: {w}");
    }
}

#[derive(Clone, Copy, PartialEq, ValueEnum)]
pub enum EngineArg {
    Native,
    Tract,
}

impl From<EngineArg> for union::Engine {
    fn from(e: EngineArg) -> Self {
        match e {
            EngineArg::Native => union::Engine::Native,
            EngineArg::Tract => union::Engine::Tract,
        }
    }
}

/// Refuses `--route` with a `--method` that does not take it ([`pipeline::Method::refuses`]).
pub fn check_route(method: pipeline::Method, model: &ModelArgs) -> Result<()> {
    if let Some(why) = method.refuses(model.route.map(Route::from)) {
        crate::usage!("{why}");
    }
    Ok(())
}

/// `--method`.
#[derive(Clone, Copy, PartialEq, ValueEnum)]
pub enum MethodArg {
    Model,
    Template,
    Hybrid,
}

impl From<MethodArg> for pipeline::Method {
    fn from(m: MethodArg) -> Self {
        use pipeline::Method;
        match m {
            MethodArg::Model => Method::Model,
            MethodArg::Template => Method::Template,
            MethodArg::Hybrid => Method::Hybrid,
        }
    }
}

/// `--plot` and how it draws (`spectrum`, `union`, `chain`).
#[derive(Args)]
pub struct PlotArgs {
    /// Also draw the spectra into FILE (.svg or .png)
    ///
    /// Also draw the spectra into FILE (.svg or .png, by the extension): each input's
    /// eigenvalues against their index and, for a union or chain, the result with its 90 %
    /// interval (and --truth's spectrum beside it).
    #[arg(long, value_name = "FILE", verbatim_doc_comment)]
    pub plot: Option<PathBuf>,
    /// How --plot draws eigenvalues
    ///
    /// How --plot draws eigenvalues: `weyl`, λᵢ·A/(4πi) (Weyl's law makes every surface's curve
    /// tend to 1, so shapes of any size share one axis; A is each input's area, and the result's
    /// and the truth's the truth's area, else the inputs' total), or `raw`, λᵢ in (file units)⁻².
    #[arg(long, value_enum, default_value_t = crate::plot::PlotScale::Weyl, requires = "plot", verbatim_doc_comment)]
    pub plot_scale: crate::plot::PlotScale,
}

impl PlotArgs {
    /// Refuses a bad --plot path, or one that exists without --force, before any work.
    pub fn check(&self, force: bool) -> Result<()> {
        if let Some(p) = &self.plot {
            crate::plot::check_path(p)?;
            crate::output::refuse_existing(p, force)?;
        }
        Ok(())
    }

    /// Draws `curves` into --plot's file, if given.
    pub fn draw(&self, title: &str, curves: &[crate::plot::Curve]) -> Result<()> {
        match &self.plot {
            Some(p) => crate::plot::write(p, title, curves, self.plot_scale),
            None => Ok(()),
        }
    }
}
