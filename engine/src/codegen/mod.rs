//! Code generation: specialised, allocation-free Rust for a reduced model.
//!
//! [`generate`] turns a model and its [`Reduction`] into an implementation
//! of [`crate::Reduced`] for a parameter struct (what `#[derive(Reduced)]`
//! expands to, and what `routh codegen` prints). Every function is a
//! straight-line [`program::Program`]: common subexpressions once, each
//! angle's sine and cosine from one `sin_cos`, shared denominators divided
//! once, integer powers as multiplications. The right-hand side computes the
//! body velocity `ξ` first and the rates from it, as one would by hand, and
//! its Jacobian is differentiated symbolically through `ξ` by the chain rule.

pub mod emit;
pub mod program;

use num_traits::Zero;
use proc_macro2::{Ident, Literal, Span, TokenStream};
use quote::{format_ident, quote};
use thiserror::Error;

use crate::cas::print::rust_symbol;
use crate::cas::{Cas, ExprId, Node, Symbol, Q};
use crate::mechanics::{reduce_unpresented, ReduceError, Reduction};
use crate::model::Model;
use emit::Source;
pub use program::OpCount;
use program::{LowerError, Program};

/// What can stop code generation.
#[derive(Debug, Error)]
pub enum CodegenError {
    /// The reduction failed.
    #[error(transparent)]
    Reduce(#[from] ReduceError),
    /// An expression cannot be turned into code.
    #[error("cannot generate `{function}`: {source}")]
    Lower {
        /// The generated function.
        function: &'static str,
        /// Why.
        source: LowerError,
    },
    /// A name cannot be a Rust identifier.
    #[error("`{0}` cannot be a Rust identifier in generated code ({1})")]
    Name(String, &'static str),
}

/// Options of [`generate`].
#[derive(Clone, Debug)]
pub struct Options {
    /// The struct the trait is implemented for.
    pub type_name: String,
    /// The path of the `routh` crate in the generated code.
    pub krate: TokenStream,
    /// Whether to implement `Default` from the parameters' defaults.
    pub default: bool,
}

impl Options {
    /// Options for `type_name` with the crate at `::routh`, no `Default`.
    pub fn new(type_name: &str) -> Options {
        Options {
            type_name: type_name.to_string(),
            krate: quote!(::routh),
            default: false,
        }
    }
}

/// The generated code and what it costs.
#[derive(Clone, Debug)]
pub struct Generated {
    /// The items: the trait implementation, the state and input layouts,
    /// the constants, and `Default` if asked for.
    pub tokens: TokenStream,
    /// The operation count of each generated function.
    pub ops: Vec<(String, OpCount)>,
    /// The program of each function, keyed `rhs`, `jacobian`,
    /// `body_velocity`, `velocities`, `state_from`, `locked_inertia`,
    /// `mechanical_connection`, `stokes_connection`,
    /// `nonholonomic_connection`, `curvature KIND I J`, `energy`,
    /// `spatial_momentum`, `constraint_residuals`, `outputs` (those the model
    /// has). Inputs: `(t, state, inputs, parameters)`, `(q, v, parameters)`
    /// or `(shape, parameters)`, in order.
    pub programs: Vec<(String, Program)>,
    /// The `(row, column)` of each output of the Jacobian's program.
    pub jacobian_entries: Vec<(usize, usize)>,
}

/// The struct name `routh codegen` uses for a model: its name in
/// UpperCamelCase (`chaplygin_beanie` → `ChaplyginBeanie`).
pub fn type_name(model: &str) -> String {
    model
        .split('_')
        .filter(|w| !w.is_empty())
        .map(|w| {
            let mut c = w.chars();
            match c.next() {
                Some(f) => f.to_ascii_uppercase().to_string() + c.as_str(),
                None => String::new(),
            }
        })
        .collect()
}

/// Reduces `model` and generates its code.
pub fn generate_model(model: &Model, opts: &Options) -> Result<Generated, CodegenError> {
    let red = reduce_unpresented(model)?;
    generate(model, &red, opts)
}

/// Formats generated items as a Rust file (prettyplease).
pub fn format(tokens: &TokenStream) -> String {
    match syn::parse2::<syn::File>(tokens.clone()) {
        Ok(file) => prettyplease::unparse(&file),
        // Generated code always parses; fall back to the raw tokens.
        Err(_) => tokens.to_string(),
    }
}

/// A Rust identifier for a model name (raw for keywords).
fn ident(name: &str) -> Result<Ident, CodegenError> {
    const RESERVED: &[&str] = &["self", "Self", "super", "crate", "_"];
    if RESERVED.contains(&name) {
        return Err(CodegenError::Name(
            name.to_string(),
            "a reserved word of Rust",
        ));
    }
    if syn::parse_str::<Ident>(name).is_ok() {
        Ok(Ident::new(name, Span::call_site()))
    } else {
        Ok(Ident::new_raw(name, Span::call_site()))
    }
}

fn sym_ident(s: &Symbol) -> Result<Ident, CodegenError> {
    ident(&rust_symbol(s))
}

fn lit(x: f64) -> TokenStream {
    let l = Literal::f64_unsuffixed(x.abs());
    if x < 0.0 {
        quote!(-#l)
    } else {
        quote!(#l)
    }
}

/// The arguments a generated function reads.
#[derive(Clone, Copy)]
enum Args {
    /// `(t, x, u)`.
    Tx,
    /// `(q, v)`.
    Qv,
    /// `(r)`.
    R,
}

struct Gen<'a> {
    model: &'a Model,
    red: &'a Reduction,
    cas: Cas,
    krate: TokenStream,
    params: Vec<(Symbol, Source)>,
    temp: String,
    ops: Vec<(String, OpCount)>,
    programs: Vec<(String, Program)>,
}

impl Gen<'_> {
    fn coords(&self) -> Vec<String> {
        self.model.coordinates()
    }

    fn sources(&self, args: Args) -> Result<Vec<(Symbol, Source)>, CodegenError> {
        let mut out = Vec::new();
        let src = |s: &Symbol, read: TokenStream| -> Result<(Symbol, Source), CodegenError> {
            Ok((
                s.clone(),
                Source {
                    name: sym_ident(s)?,
                    read,
                },
            ))
        };
        match args {
            Args::Tx => {
                out.push(src(&Symbol::new("t", 0), quote!(__t))?);
                for (i, s) in self.red.equations.state.iter().enumerate() {
                    out.push(src(s, quote!(__x[#i]))?);
                }
                for (i, s) in self.red.equations.inputs.iter().enumerate() {
                    out.push(src(s, quote!(__u[#i]))?);
                }
            }
            Args::Qv => {
                for (i, c) in self.coords().iter().enumerate() {
                    out.push(src(&Symbol::new(c, 0), quote!(__q[#i]))?);
                }
                for (i, c) in self.coords().iter().enumerate() {
                    out.push(src(&Symbol::new(c, 1), quote!(__v[#i]))?);
                }
            }
            Args::R => {
                for (i, c) in self.model.shape_coords.iter().enumerate() {
                    out.push(src(&Symbol::new(c, 0), quote!(__r[#i]))?);
                }
            }
        }
        out.extend(self.params.iter().cloned());
        Ok(out)
    }

    /// Lowers `outputs` (with `intermediates` computed first and bound to
    /// their symbols) and prints the body.
    fn body(
        &mut self,
        function: &'static str,
        key: String,
        args: Args,
        intermediates: &[(Symbol, ExprId)],
        outputs: &[ExprId],
    ) -> Result<emit::Body, CodegenError> {
        let sources = self.sources(args)?;
        let syms: Vec<Symbol> = sources.iter().map(|(s, _)| s.clone()).collect();
        let mut p = Program::new(&syms);
        let params: Vec<Symbol> = self.params.iter().map(|(s, _)| s.clone()).collect();
        p.set_invariant(&params);
        let err = |source| CodegenError::Lower { function, source };
        let mut inter = Vec::with_capacity(intermediates.len());
        for (s, e) in intermediates {
            if syms.contains(s) {
                continue;
            }
            let e = split_fractions(&mut self.cas, *e);
            let e = take_out_content(&mut self.cas, e);
            p.prefer(&self.cas, e);
            inter.push((s, e));
        }
        for (s, e) in inter {
            let v = p.lower(&self.cas, e).map_err(err)?;
            let v = p.positive(v);
            p.bind(s.clone(), v);
        }
        // Each output in its canonical form (sines to the first power) or
        // with cosines to the first power, whichever makes the whole
        // program cheaper: greedily first, then (for a handful of choices)
        // revisited with every other output in place.
        let mut candidates: Vec<Vec<ExprId>> = Vec::with_capacity(outputs.len());
        for &e in outputs {
            let mut cs = vec![e];
            if let Some(alt) = self.cas.cosine_reduced_form(e) {
                cs.push(alt);
            }
            let cs = cs
                .into_iter()
                .map(|c| {
                    let c = split_fractions(&mut self.cas, c);
                    take_out_content(&mut self.cas, c)
                })
                .collect();
            candidates.push(cs);
        }
        let base = p;
        let mut choice = vec![0usize; outputs.len()];
        let mut greedy = base.clone();
        for (i, cs) in candidates.iter().enumerate() {
            let mut best: Option<(usize, Program)> = None;
            for (k, &c) in cs.iter().enumerate() {
                let mut trial = greedy.clone();
                trial.lower(&self.cas, c).map_err(err)?;
                let cost = trial.len() - greedy.len();
                if best.as_ref().is_none_or(|b| cost < b.0) {
                    best = Some((cost, trial));
                    choice[i] = k;
                }
            }
            greedy = best.expect("one candidate at least").1;
        }
        let build =
            |cas: &Cas, choice: &[usize]| -> Result<(Program, Vec<program::V>), LowerError> {
                let mut p = base.clone();
                let mut outs = Vec::with_capacity(choice.len());
                for (cs, &k) in candidates.iter().zip(choice) {
                    let v = p.lower(cas, cs[k])?;
                    outs.push(p.positive(v));
                }
                Ok((p, outs))
            };
        let total = |cas: &Cas, choice: &[usize]| -> Result<usize, LowerError> {
            let (p, outs) = build(cas, choice)?;
            Ok(p.finish(&outs).count().total())
        };
        let open: Vec<usize> = (0..outputs.len())
            .filter(|&i| candidates[i].len() > 1)
            .collect();
        if !open.is_empty() && open.len() <= 12 {
            let mut cost = total(&self.cas, &choice).map_err(err)?;
            for _round in 0..2 {
                let mut improved = false;
                for &i in &open {
                    for k in 0..candidates[i].len() {
                        if k == choice[i] {
                            continue;
                        }
                        let mut c2 = choice.clone();
                        c2[i] = k;
                        let t = total(&self.cas, &c2).map_err(err)?;
                        if t < cost {
                            cost = t;
                            choice = c2;
                            improved = true;
                        }
                    }
                }
                if !improved {
                    break;
                }
            }
        }
        let (p, outs) = build(&self.cas, &choice).map_err(err)?;
        let p = p.finish(&outs);
        let count = p.count();
        match self.ops.iter_mut().find(|(n, _)| n == function) {
            Some((_, c)) => {
                c.add += count.add;
                c.mul += count.mul;
                c.div += count.div;
                c.neg += count.neg;
                c.func += count.func;
            }
            None => self.ops.push((function.to_string(), count)),
        }
        let srcs: Vec<Source> = sources.into_iter().map(|(_, s)| s).collect();
        let body = emit::body(&p, &srcs, &self.temp);
        self.programs.push((key, p));
        Ok(body)
    }

    fn vector(&self, n: usize, outs: &[TokenStream]) -> TokenStream {
        let k = &self.krate;
        quote!(#k::nalgebra::SVector::<f64, #n>::from([#(#outs),*]))
    }

    fn matrix(&self, r: usize, c: usize, outs: &[TokenStream]) -> TokenStream {
        let k = &self.krate;
        quote!(#k::nalgebra::SMatrix::<f64, #r, #c>::from_row_slice(&[#(#outs),*]))
    }

    fn xi_intermediates(&self) -> Vec<(Symbol, ExprId)> {
        self.red
            .xi
            .iter()
            .cloned()
            .zip(self.red.equations.xi.iter().copied())
            .collect()
    }

    /// Rows of the right-hand side, with ξ as intermediates.
    fn rows(&self) -> &[ExprId] {
        let eq = &self.red.equations;
        if eq.staged.len() == eq.rhs.len() {
            &eq.staged
        } else {
            &eq.rhs
        }
    }

    /// The velocity of every coordinate, in state terms (ξ intermediates).
    fn velocity_rows(&self) -> Vec<ExprId> {
        let eq = &self.red.equations;
        let rows = self.rows();
        self.coords()
            .iter()
            .map(|c| {
                let s = Symbol::new(c, 0);
                let i = eq
                    .state
                    .iter()
                    .position(|x| *x == s)
                    .expect("every coordinate is in the state");
                rows[i]
            })
            .collect()
    }
}

/// Generates the code of `model` from its reduction.
pub fn generate(model: &Model, red: &Reduction, opts: &Options) -> Result<Generated, CodegenError> {
    let ty = ident(&opts.type_name)?;
    let k = opts.krate.clone();
    let mut params = Vec::new();
    for p in &model.params {
        let s = Symbol::new(&p.name, 0);
        let f = ident(&p.name)?;
        params.push((
            s,
            Source {
                name: f.clone(),
                read: quote!(self.#f),
            },
        ));
    }
    // Temporaries `w0, w1, …`, renamed if a model name looks like one.
    let mut temp = "w".to_string();
    let names: Vec<String> = red
        .equations
        .state
        .iter()
        .chain(&red.equations.inputs)
        .map(rust_symbol)
        .chain(model.params.iter().map(|p| p.name.clone()))
        .chain(model.coordinates().iter().map(|c| format!("{c}_dot")))
        .collect();
    while names.iter().any(|n| {
        n.strip_prefix(temp.as_str())
            .is_some_and(|rest| !rest.is_empty() && rest.bytes().all(|b| b.is_ascii_digit()))
    }) {
        temp.push('_');
    }
    let mut g = Gen {
        model,
        red,
        cas: red.cas.clone(),
        krate: k.clone(),
        params,
        temp,
        ops: Vec::new(),
        programs: Vec::new(),
    };
    let eq = &red.equations;
    let ns = eq.state.len();
    let nu = eq.inputs.len();
    let nq = model.coordinates().len();
    let n = red.group.dim();
    let m = model.shape_coords.len();
    let no = model.outputs.len();
    let nk = model.constraints.len();
    let name = &model.name;
    let xi = g.xi_intermediates();

    // rhs
    let rows = g.rows().to_vec();
    let b = g.body("rhs", "rhs".to_string(), Args::Tx, &xi, &rows)?;
    let (stmts, ret) = (&b.stmts, g.vector(ns, &b.outputs));
    let rhs = quote! {
        #[doc = concat!("The reduced equations of motion of `", #name, "`: the time derivative of the state.")]
        #[inline]
        fn rhs(&self, __t: f64, __x: &Self::State, __u: &Self::Input) -> Self::State {
            #stmts
            #ret
        }
    };

    // Jacobian, by the chain rule through ξ.
    let state = eq.state.clone();
    let mut entries: Vec<(usize, usize, ExprId)> = Vec::new();
    {
        let cas = &mut g.cas;
        let dxi: Vec<Vec<ExprId>> = xi
            .iter()
            .map(|(_, e)| state.iter().map(|s| cas.diff(*e, s)).collect())
            .collect();
        for (r, &row) in rows.iter().enumerate() {
            let drow_xi: Vec<ExprId> = xi.iter().map(|(s, _)| cas.diff(row, s)).collect();
            for (c, s) in state.iter().enumerate() {
                let mut terms = vec![cas.diff(row, s)];
                for (i, &d) in drow_xi.iter().enumerate() {
                    if cas.arena().as_num(d).is_some_and(|q| q.is_zero()) {
                        continue;
                    }
                    terms.push(cas.mul2(d, dxi[i][c]));
                }
                let e = cas.add(&terms);
                if !cas.arena().as_num(e).is_some_and(|q| q.is_zero()) {
                    entries.push((r, c, e));
                }
            }
        }
    }
    let exprs: Vec<ExprId> = entries.iter().map(|e| e.2).collect();
    let b = g.body("jacobian", "jacobian".to_string(), Args::Tx, &xi, &exprs)?;
    let sets = entries
        .iter()
        .zip(&b.outputs)
        .map(|(&(r, c, _), o)| quote!(__j[(#r, #c)] = #o;));
    let stmts = &b.stmts;
    let jac = quote! {
        #[doc = concat!("The Jacobian of the right-hand side of `", #name, "` with respect to the state.")]
        #[inline]
        fn jacobian(&self, __t: f64, __x: &Self::State, __u: &Self::Input) -> Self::Jacobian {
            #stmts
            let mut __j = #k::nalgebra::SMatrix::<f64, #ns, #ns>::zeros();
            #(#sets)*
            __j
        }
    };

    // Body velocity.
    let xis: Vec<ExprId> = eq.xi.clone();
    let b = g.body(
        "body_velocity",
        "body_velocity".to_string(),
        Args::Tx,
        &[],
        &xis,
    )?;
    let (stmts, ret) = (&b.stmts, g.vector(n, &b.outputs));
    let body_velocity = quote! {
        #[doc = concat!("The body velocity ξ of `", #name, "`.")]
        #[inline]
        fn body_velocity(&self, __t: f64, __x: &Self::State, __u: &Self::Input) -> Self::Algebra {
            #stmts
            #ret
        }
    };

    // Coordinates and velocities of a state.
    let coord_idx: Vec<usize> = model
        .coordinates()
        .iter()
        .map(|c| {
            let s = Symbol::new(c, 0);
            eq.state.iter().position(|x| *x == s).expect("in the state")
        })
        .collect();
    let reads: Vec<TokenStream> = coord_idx.iter().map(|i| quote!(__x[#i])).collect();
    let ret = g.vector(nq, &reads);
    let coordinates = quote! {
        #[doc = concat!("The configuration coordinates of a state of `", #name, "`.")]
        #[inline]
        fn coordinates(&self, __x: &Self::State) -> Self::Coords {
            #ret
        }
    };
    let vrows = g.velocity_rows();
    let b = g.body(
        "velocities",
        "velocities".to_string(),
        Args::Tx,
        &xi,
        &vrows,
    )?;
    let (stmts, ret) = (&b.stmts, g.vector(nq, &b.outputs));
    let velocities = quote! {
        #[doc = concat!("The configuration velocities of a state of `", #name, "`.")]
        #[inline]
        fn velocities(&self, __t: f64, __x: &Self::State, __u: &Self::Input) -> Self::Coords {
            #stmts
            #ret
        }
    };

    // The state from coordinates and velocities.
    let body_xi: Vec<(Symbol, ExprId)> = red
        .xi
        .iter()
        .cloned()
        .zip(red.group.body_velocity.iter().copied())
        .collect();
    let momenta = momenta_of(&mut g, red)?;
    let mut state_exprs = Vec::with_capacity(ns);
    for s in &eq.state {
        if let Some(i) = red.momenta.iter().position(|p| p == s) {
            state_exprs.push(momenta[i]);
        } else {
            state_exprs.push(g.cas.symbol(s.clone()));
        }
    }
    let b = g.body(
        "state_from",
        "state_from".to_string(),
        Args::Qv,
        &body_xi,
        &state_exprs,
    )?;
    let (stmts, ret) = (&b.stmts, g.vector(ns, &b.outputs));
    let state_from = quote! {
        #[doc = concat!("The reduced state of `", #name, "` at coordinates q moving with velocities v.")]
        #[inline]
        fn state_from(&self, __q: &Self::Coords, __v: &Self::Coords) -> Self::State {
            #stmts
            #ret
        }
    };

    // Shape functions.
    let shape_fn = |g: &mut Gen<'_>,
                    f: &'static str,
                    what: &str,
                    mat: Option<&crate::cas::Matrix>,
                    ret_ty: TokenStream|
     -> Result<TokenStream, CodegenError> {
        let fname = Ident::new(f, Span::call_site());
        let doc = format!("{what} of `{name}`.");
        let Some(mat) = mat else {
            let doc = format!("{what} of `{name}`: the model has none.");
            return Ok(quote! {
                #[doc = #doc]
                #[inline]
                fn #fname(&self, __r: &Self::Shape) -> Option<#ret_ty> {
                    None
                }
            });
        };
        let (rows, cols) = (mat.rows(), mat.cols());
        let es: Vec<ExprId> = (0..rows)
            .flat_map(|i| (0..cols).map(move |j| (i, j)))
            .map(|(i, j)| mat.get(i, j))
            .collect();
        let b = g.body(f, f.to_string(), Args::R, &[], &es)?;
        let (stmts, ret) = (&b.stmts, g.matrix(rows, cols, &b.outputs));
        Ok(quote! {
            #[doc = #doc]
            #[inline]
            fn #fname(&self, __r: &Self::Shape) -> Option<#ret_ty> {
                #stmts
                Some(#ret)
            }
        })
    };
    let mut shape_fns = Vec::new();
    for (f, what, mat, ty) in [
        (
            "locked_inertia",
            "The locked inertia I_loc",
            red.locked_inertia.as_ref(),
            quote!(Self::Inertia),
        ),
        (
            "mechanical_connection",
            "The mechanical connection A_mech",
            red.mechanical_connection.as_ref(),
            quote!(Self::Connection),
        ),
        (
            "stokes_connection",
            "The Stokes connection A_Stokes",
            red.stokes_connection.as_ref(),
            quote!(Self::Connection),
        ),
        (
            "nonholonomic_connection",
            "The nonholonomic connection",
            red.nonholonomic_connection.as_ref(),
            quote!(Self::Connection),
        ),
    ] {
        shape_fns.push(shape_fn(&mut g, f, what, mat, ty)?);
    }

    // Curvature.
    let mut arms = Vec::new();
    for (kind, curv) in &red.curvature {
        let variant = match *kind {
            "mechanical" => quote!(#k::Connection::Mechanical),
            "stokes" => quote!(#k::Connection::Stokes),
            _ => quote!(#k::Connection::Nonholonomic),
        };
        arms.push(quote!((#variant, __i, __j) if __i == __j && __i < #m => {
            Some(#k::nalgebra::SVector::<f64, #n>::zeros())
        }));
        for ((i, j), v) in curv {
            let b = g.body(
                "curvature",
                format!("curvature {kind} {i} {j}"),
                Args::R,
                &[],
                v,
            )?;
            let (stmts, ret) = (&b.stmts, g.vector(n, &b.outputs));
            arms.push(quote!((#variant, #i, #j) => {
                #stmts
                Some(#ret)
            }));
            arms.push(
                quote!((#variant, #j, #i) => self.curvature(__which, __r, #i, #j).map(|__c| -__c),),
            );
        }
    }
    let curvature = quote! {
        #[doc = concat!("The curvature DA(∂_i, ∂_j) of a connection of `", #name, "`, if the model has it.")]
        fn curvature(&self, __which: #k::Connection, __r: &Self::Shape, __i: usize, __j: usize) -> Option<Self::Algebra> {
            match (__which, __i, __j) {
                #(#arms)*
                _ => None,
            }
        }
    };

    // Energy, momentum, constraints, outputs.
    let energy = match crate::mechanics::energy(&mut g.cas, model) {
        Some(e) => {
            let e = g.cas.simplify(e).unwrap_or(e);
            let b = g.body("energy", "energy".to_string(), Args::Qv, &[], &[e])?;
            let (stmts, ret) = (&b.stmts, &b.outputs[0]);
            quote! {
                #[doc = concat!("The energy of `", #name, "`: Σ v ∂L/∂v − L.")]
                #[inline]
                fn energy(&self, __q: &Self::Coords, __v: &Self::Coords) -> Option<f64> {
                    #stmts
                    Some(#ret)
                }
            }
        }
        None => quote! {
            #[doc = concat!("The energy of `", #name, "`: the model has no Lagrangian.")]
            fn energy(&self, __q: &Self::Coords, __v: &Self::Coords) -> Option<f64> {
                None
            }
        },
    };
    let momentum = match &red.spatial_momentum {
        Some(j) => {
            let b = g.body(
                "spatial_momentum",
                "spatial_momentum".to_string(),
                Args::Qv,
                &[],
                j,
            )?;
            let (stmts, ret) = (&b.stmts, g.vector(n, &b.outputs));
            quote! {
                #[doc = concat!("The spatial momentum J of `", #name, "`.")]
                #[inline]
                fn spatial_momentum(&self, __q: &Self::Coords, __v: &Self::Coords) -> Option<Self::Algebra> {
                    #stmts
                    Some(#ret)
                }
            }
        }
        None => quote! {
            #[doc = concat!("The spatial momentum of `", #name, "`: the model has no Lagrangian.")]
            fn spatial_momentum(&self, __q: &Self::Coords, __v: &Self::Coords) -> Option<Self::Algebra> {
                None
            }
        },
    };
    let cons: Vec<ExprId> = model.constraints.iter().map(|c| c.expr).collect();
    let b = g.body(
        "constraint_residuals",
        "constraint_residuals".to_string(),
        Args::Qv,
        &[],
        &cons,
    )?;
    let (stmts, ret) = (&b.stmts, g.vector(nk, &b.outputs));
    let residuals = quote! {
        #[doc = concat!("The constraint residuals ⟨ω_k, v⟩ of `", #name, "`.")]
        #[inline]
        fn constraint_residuals(&self, __q: &Self::Coords, __v: &Self::Coords) -> Self::Residuals {
            #stmts
            #ret
        }
    };
    let mut out_inter = xi.clone();
    for (c, &row) in model.coordinates().iter().zip(&vrows) {
        out_inter.push((Symbol::new(c, 1), row));
    }
    let outs: Vec<ExprId> = model.outputs.iter().map(|o| o.expr).collect();
    let b = g.body(
        "outputs",
        "outputs".to_string(),
        Args::Tx,
        &out_inter,
        &outs,
    )?;
    let (stmts, ret) = (&b.stmts, g.vector(no, &b.outputs));
    let outputs = quote! {
        #[doc = concat!("The named outputs of `", #name, "`.")]
        #[inline]
        fn outputs(&self, __t: f64, __x: &Self::State, __u: &Self::Input) -> Self::Outputs {
            #stmts
            #ret
        }
    };

    // Names and layouts.
    let strs = |xs: &[String]| -> Vec<TokenStream> { xs.iter().map(|s| quote!(#s)).collect() };
    let state_names: Vec<String> = eq.state.iter().map(|s| s.to_string()).collect();
    let input_names: Vec<String> = eq.inputs.iter().map(|s| s.to_string()).collect();
    let coord_names = model.coordinates();
    let param_names: Vec<String> = model.params.iter().map(|p| p.name.clone()).collect();
    let output_names: Vec<String> = model.outputs.iter().map(|o| o.name.clone()).collect();
    let (sn, inn, cn, pn, on) = (
        strs(&state_names),
        strs(&input_names),
        strs(&coord_names),
        strs(&param_names),
        strs(&output_names),
    );
    let defaults: Vec<TokenStream> = model.params.iter().map(|p| lit(p.default)).collect();
    let group = model.group.name();
    let case = red.case.name();
    let np = model.params.len();
    let rhs_ops = g
        .ops
        .iter()
        .find(|(f, _)| f == "rhs")
        .map_or(0, |(_, c)| c.total());
    let state_ty = format_ident!("{}State", ty);
    let input_ty = format_ident!("{}Input", ty);
    let layout = |lty: &Ident, syms: &[Symbol], what: &str| -> Result<TokenStream, CodegenError> {
        let fields = syms.iter().map(sym_ident).collect::<Result<Vec<_>, _>>()?;
        let len = syms.len();
        let idx: Vec<usize> = (0..len).collect();
        let docs: Vec<String> = syms.iter().map(|s| format!("`{s}`")).collect();
        let doc = format!("The {what} of [`{ty}`], by name.");
        Ok(quote! {
            #[doc = #doc]
            #[derive(Clone, Copy, Debug, Default, PartialEq)]
            #[allow(non_snake_case)]
            pub struct #lty {
                #( #[doc = #docs] pub #fields: f64, )*
            }
            impl From<#lty> for #k::nalgebra::SVector<f64, #len> {
                fn from(__s: #lty) -> Self {
                    #k::nalgebra::SVector::<f64, #len>::from([#(__s.#fields),*])
                }
            }
            impl From<#k::nalgebra::SVector<f64, #len>> for #lty {
                fn from(__v: #k::nalgebra::SVector<f64, #len>) -> Self {
                    #lty { #( #fields: __v[#idx], )* }
                }
            }
        })
    };
    let state_layout = layout(&state_ty, &eq.state, "reduced state")?;
    let input_layout = layout(&input_ty, &eq.inputs, "inputs")?;
    let default_impl = if opts.default {
        let fields = model
            .params
            .iter()
            .map(|p| ident(&p.name))
            .collect::<Result<Vec<_>, _>>()?;
        quote! {
            impl ::core::default::Default for #ty {
                /// The model's parameter defaults.
                fn default() -> Self {
                    #ty { #( #fields: #defaults, )* }
                }
            }
        }
    } else {
        quote!()
    };
    let ng = n;
    let pfields = model
        .params
        .iter()
        .map(|p| ident(&p.name))
        .collect::<Result<Vec<_>, _>>()?;
    let pidx: Vec<usize> = (0..np).collect();
    let tokens = quote! {
        #[allow(non_snake_case, clippy::all)]
        impl #ty {
            /// The model's name.
            pub const MODEL: &'static str = #name;
            /// The state, in order.
            pub const STATE: [&'static str; #ns] = [#(#sn),*];
            /// The inputs, in order.
            pub const INPUTS: [&'static str; #nu] = [#(#inn),*];
            /// The configuration coordinates: group, then shape.
            pub const COORDINATES: [&'static str; #nq] = [#(#cn),*];
            /// The parameters, in declared order.
            pub const PARAMETERS: [&'static str; #np] = [#(#pn),*];
            /// The parameters' defaults, in the same order.
            pub const DEFAULTS: [f64; #np] = [#(#defaults),*];
            /// The named outputs.
            pub const OUTPUTS: [&'static str; #no] = [#(#on),*];
            /// Arithmetic operations of one right-hand side evaluation
            /// (a `sin_cos` counts as one).
            pub const RHS_OPS: usize = #rhs_ops;

            /// The parameters from values in [`Self::PARAMETERS`] order.
            pub fn from_parameters(__p: [f64; #np]) -> Self {
                #ty { #( #pfields: __p[#pidx], )* }
            }

            /// The parameters' values in [`Self::PARAMETERS`] order.
            pub fn parameters(&self) -> [f64; #np] {
                [#( self.#pfields ),*]
            }
        }

        #state_layout
        #input_layout
        #default_impl

        #[allow(non_snake_case, unused_parens, clippy::all)]
        impl #k::Reduced for #ty {
            type State = #k::nalgebra::SVector<f64, #ns>;
            type Input = #k::nalgebra::SVector<f64, #nu>;
            type Jacobian = #k::nalgebra::SMatrix<f64, #ns, #ns>;
            type Coords = #k::nalgebra::SVector<f64, #nq>;
            type Algebra = #k::nalgebra::SVector<f64, #ng>;
            type Shape = #k::nalgebra::SVector<f64, #m>;
            type Connection = #k::nalgebra::SMatrix<f64, #ng, #m>;
            type Inertia = #k::nalgebra::SMatrix<f64, #ng, #ng>;
            type Outputs = #k::nalgebra::SVector<f64, #no>;
            type Residuals = #k::nalgebra::SVector<f64, #nk>;

            fn info(&self) -> #k::Info {
                #k::Info {
                    name: #name.to_string(),
                    group: #group.to_string(),
                    case: #case.to_string(),
                    coordinates: Self::COORDINATES.iter().map(|s| s.to_string()).collect(),
                    group_dim: #ng,
                    state: Self::STATE.iter().map(|s| s.to_string()).collect(),
                    inputs: Self::INPUTS.iter().map(|s| s.to_string()).collect(),
                    parameters: Self::PARAMETERS
                        .iter()
                        .zip(Self::DEFAULTS)
                        .map(|(s, d)| (s.to_string(), d))
                        .collect(),
                    outputs: Self::OUTPUTS.iter().map(|s| s.to_string()).collect(),
                    constraints: #nk,
                }
            }
            #rhs
            #jac
            #body_velocity
            #coordinates
            #velocities
            #state_from
            #(#shape_fns)*
            #curvature
            #energy
            #momentum
            #residuals
            #outputs
        }
    };
    Ok(Generated {
        tokens: tidy(tokens),
        ops: g.ops,
        programs: g.programs,
        jacobian_entries: entries.iter().map(|&(r, c, _)| (r, c)).collect(),
    })
}

/// The momenta of the state in coordinates and velocities, with the body
/// velocity as the symbols `xi_…` (bound by the caller).
fn momenta_of(g: &mut Gen<'_>, red: &Reduction) -> Result<Vec<ExprId>, CodegenError> {
    if red.momenta.is_empty() {
        return Ok(Vec::new());
    }
    let mu = red
        .body_momentum
        .clone()
        .expect("momenta come with a Lagrangian");
    match (&red.constraint_basis, &red.momentum_inverse) {
        (Some(f), Some(_)) => {
            let cas = &mut g.cas;
            Ok((0..f.cols())
                .map(|a| {
                    let terms: Vec<ExprId> = (0..f.rows())
                        .map(|k| cas.mul2(mu[k], f.get(k, a)))
                        .collect();
                    cas.add(&terms)
                })
                .collect())
        }
        _ => Ok(mu),
    }
}

/// Splits a fraction over a product of denominators into partial
/// fractions where that is cheaper: `N/(m·d)` with `N = m·Q + R` and `R`
/// divisible by `d` is `Q/d + (R/d)/m` (the body velocity `I⁻¹p` has this
/// shape: `p_y/m − l ξ_θ` rather than one fraction over `m (J_B + J_J)`).
/// Applied to each term of a sum.
fn split_fractions(cas: &mut Cas, e: ExprId) -> ExprId {
    let terms: Vec<ExprId> = match cas.arena().node(e) {
        Node::Add(xs) => xs.to_vec(),
        _ => return split_term(cas, e),
    };
    let split: Vec<ExprId> = terms.iter().map(|&t| split_term(cas, t)).collect();
    if split == terms {
        return e;
    }
    cas.add(&split)
}

/// `e` with the factors common to all terms of its sums taken out
/// (`a·x + a·y` as `a·(x + y)`), in every factor of every term: a sum
/// divided by a denominator then shares its quotient with other values.
fn take_out_content(cas: &mut Cas, e: ExprId) -> ExprId {
    let terms: Vec<ExprId> = match cas.arena().node(e) {
        Node::Add(xs) => xs.to_vec(),
        _ => vec![e],
    };
    let mut out = Vec::with_capacity(terms.len());
    for t in &terms {
        let fs: Vec<ExprId> = match cas.arena().node(*t) {
            Node::Mul(xs) => xs.to_vec(),
            _ => vec![*t],
        };
        let fs2: Vec<ExprId> = fs.iter().map(|&f| content_form(cas, f)).collect();
        out.push(if fs2 == fs { *t } else { cas.mul(&fs2) });
    }
    if out == terms {
        return e;
    }
    if terms.len() == 1 {
        return out[0];
    }
    cas.add(&out)
}

/// A sum with its common monomial factor outside: `content · (sum/content)`.
fn content_form(cas: &mut Cas, s: ExprId) -> ExprId {
    let Node::Add(xs) = cas.arena().node(s) else {
        return s;
    };
    let xs = xs.to_vec();
    let a = cas.arena();
    // (base, exponent) of the positive integer powers of a term.
    let powers = |t: ExprId| -> Vec<(ExprId, i64)> {
        let fs: Vec<ExprId> = match a.node(t) {
            Node::Mul(ys) => ys.to_vec(),
            _ => vec![t],
        };
        fs.into_iter()
            .filter_map(|f| match a.node(f) {
                Node::Num(_) => None,
                Node::Pow(b, k) => a
                    .as_num(*k)
                    .filter(|q| q.is_integer() && q.is_positive())
                    .and_then(|q| q.small())
                    .map(|(n, _)| (*b, n)),
                _ => Some((f, 1)),
            })
            .collect()
    };
    let mut common = powers(xs[0]);
    for &t in &xs[1..] {
        let p = powers(t);
        common = common
            .into_iter()
            .filter_map(|(b, k)| p.iter().find(|x| x.0 == b).map(|x| (b, k.min(x.1))))
            .collect();
        if common.is_empty() {
            return s;
        }
    }
    let content: Vec<ExprId> = common.iter().map(|&(b, k)| cas.powi(b, k)).collect();
    let content = cas.mul(&content);
    let m1 = cas.int(-1);
    let inv = cas.pow(content, m1);
    let inner: Vec<ExprId> = xs.iter().map(|&t| cas.mul2(t, inv)).collect();
    let inner = cas.add(&inner);
    cas.mul2(content, inner)
}

fn split_term(cas: &mut Cas, t: ExprId) -> ExprId {
    let Node::Mul(fs) = cas.arena().node(t) else {
        return t;
    };
    let fs = fs.to_vec();
    let a = cas.arena();
    let is_inv = |f: ExprId| match a.node(f) {
        Node::Pow(_, k) => a.as_num(*k).is_some_and(|q| q.is_negative()),
        _ => false,
    };
    let sums: Vec<ExprId> = fs
        .iter()
        .copied()
        .filter(|&f| matches!(a.node(f), Node::Add(_)))
        .collect();
    let invs: Vec<ExprId> = fs.iter().copied().filter(|&f| is_inv(f)).collect();
    if sums.len() != 1 || invs.len() < 2 {
        return t;
    }
    let n = sums[0];
    let Node::Add(nterms) = a.node(n) else {
        return t;
    };
    let nterms = nterms.to_vec();
    let others: Vec<ExprId> = fs
        .iter()
        .copied()
        .filter(|&f| f != n && !is_inv(f))
        .collect();
    for (i, &inv) in invs.iter().enumerate() {
        let a = cas.arena();
        let Node::Pow(b, k) = *a.node(inv) else {
            continue;
        };
        let minus_one = Q::from_integer((-1).into());
        if !matches!(a.node(b), Node::Sym(_)) || a.as_num(k) != Some(&minus_one) {
            continue;
        }
        let has_b = |t: ExprId| {
            match a.node(t) {
            Node::Mul(xs) => xs.contains(&b) || xs.iter().any(|&x| matches!(a.node(x), Node::Pow(bb, kk) if *bb == b && a.as_num(*kk).is_some_and(|q| q.is_positive()))),
            _ => t == b,
        }
        };
        let (div, rest): (Vec<ExprId>, Vec<ExprId>) = nterms.iter().partition(|&&t| has_b(t));
        if div.is_empty() || rest.is_empty() {
            continue;
        }
        let other_den: Vec<ExprId> = invs
            .iter()
            .enumerate()
            .filter(|&(j, _)| j != i)
            .map(|(_, &d)| d)
            .collect();
        let r = cas.add(&rest);
        let mut rd = vec![r];
        rd.extend(&other_den);
        let rq = cas.mul(&rd);
        let Ok(rq) = cas.simplify(rq) else {
            continue;
        };
        if has_denominator(cas, rq) {
            continue;
        }
        let q: Vec<ExprId> = div.iter().map(|&t| cas.mul2(t, inv)).collect();
        let q = cas.add(&q);
        let mut p1 = others.clone();
        p1.push(q);
        p1.extend(&other_den);
        let p1 = cas.mul(&p1);
        let mut p2 = others.clone();
        p2.push(rq);
        p2.push(inv);
        let p2 = cas.mul(&p2);
        return cas.add2(p1, p2);
    }
    t
}

/// Whether `e` divides by anything.
fn has_denominator(cas: &Cas, e: ExprId) -> bool {
    let a = cas.arena();
    match a.node(e) {
        Node::Pow(b, k) => {
            a.as_num(*k).is_some_and(|q| q.is_negative()) || has_denominator(cas, *b)
        }
        Node::Add(xs) | Node::Mul(xs) => xs.iter().any(|&x| has_denominator(cas, x)),
        Node::Func(_, x) => has_denominator(cas, *x),
        _ => false,
    }
}

/// Makes generated tokens read as written by hand: integer literals
/// without their `usize` suffix, `concat!` of string literals folded into
/// one literal, and doc strings starting with a space (`/// text`).
fn tidy(tokens: TokenStream) -> TokenStream {
    use proc_macro2::{Group, TokenTree};
    let trees: Vec<TokenTree> = tokens.into_iter().collect();
    let mut out: Vec<TokenTree> = Vec::with_capacity(trees.len());
    let mut i = 0;
    while i < trees.len() {
        match &trees[i] {
            TokenTree::Ident(id) if id == "concat" => {
                // concat!("a", "b", …) of literals only.
                if let (Some(TokenTree::Punct(bang)), Some(TokenTree::Group(g))) =
                    (trees.get(i + 1), trees.get(i + 2))
                {
                    if bang.as_char() == '!' {
                        if let Some(text) = concat_literals(g) {
                            out.push(TokenTree::Literal(Literal::string(&text)));
                            i += 3;
                            continue;
                        }
                    }
                }
                out.push(trees[i].clone());
            }
            TokenTree::Literal(l) => {
                let t = l.to_string();
                match t
                    .strip_suffix("usize")
                    .and_then(|d| d.parse::<usize>().ok())
                {
                    Some(n) => out.push(TokenTree::Literal(Literal::usize_unsuffixed(n))),
                    None => out.push(trees[i].clone()),
                }
            }
            TokenTree::Group(g) => {
                let mut inner = tidy(g.stream());
                // `#[doc = "…"]`: a space after `///`.
                if g.delimiter() == proc_macro2::Delimiter::Bracket {
                    inner = space_doc(inner);
                }
                let mut ng = Group::new(g.delimiter(), inner);
                ng.set_span(g.span());
                out.push(TokenTree::Group(ng));
            }
            t => out.push(t.clone()),
        }
        i += 1;
    }
    out.into_iter().collect()
}

/// The text of `("a", "b", …)` when every element is a plain string literal.
fn concat_literals(g: &proc_macro2::Group) -> Option<String> {
    use proc_macro2::TokenTree;
    let mut text = String::new();
    for t in g.stream() {
        match t {
            TokenTree::Punct(p) if p.as_char() == ',' => {}
            TokenTree::Literal(l) => {
                let s: syn::LitStr = syn::parse2(TokenTree::Literal(l).into()).ok()?;
                text.push_str(&s.value());
            }
            _ => return None,
        }
    }
    Some(text)
}

fn space_doc(attr: TokenStream) -> TokenStream {
    use proc_macro2::TokenTree;
    let trees: Vec<TokenTree> = attr.clone().into_iter().collect();
    if let [TokenTree::Ident(id), TokenTree::Punct(eq), TokenTree::Literal(l)] = &trees[..] {
        if id == "doc" && eq.as_char() == '=' {
            if let Ok(s) = syn::parse2::<syn::LitStr>(TokenTree::Literal(l.clone()).into()) {
                let v = s.value();
                if !v.starts_with(' ') {
                    let lit = Literal::string(&format!(" {v}"));
                    return quote!(doc = #lit);
                }
            }
        }
    }
    attr
}
