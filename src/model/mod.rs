//! The boom model (model.md sections 1-5).
//!
//! A constant [`Model`] built once from a validated boom file
//! ([`crate::config::BoomSpec`]), and a reusable [`Workspace`]; the
//! algorithms are plain functions of `(model, workspace, state)` in
//! [`kinematics`], [`dynamics`], [`statics`] and [`modal`].
//!
//! ## Coordinates (model.md section 1)
//! `z` holds, link by link, the relative joint angle `alpha_i` followed by the
//! link's modal coordinates `q_i1 .. q_im` (interleaved ordering: link `i`'s
//! block starts at [`LinkModel::offset`]). Use [`Model::alpha_index`] and
//! [`Model::q_index`] rather than computing indices by hand.

pub mod dynamics;
pub mod kinematics;
pub mod linalg;
pub mod modal;
pub mod shapes;
pub mod statics;

use crate::config::{BeamKinematics, BoomSpec};
use shapes::{CantileverMode, MAX_MODES, gauss_legendre};

/// A mass-carrying point of a link, with its mode-shape data precomputed:
/// either a Gauss quadrature point of the distributed mass or a point mass.
#[derive(Debug, Clone)]
pub struct MassPoint {
    /// m, position along the undeformed link from its base.
    pub x: f64,
    /// kg, mass lumped at this point (quadrature weight times `rho l`).
    pub mass: f64,
    /// `phi_p(x / l)`, m per m of modal coordinate.
    pub phi: [f64; MAX_MODES],
    /// `G_pr(x) = int_0^x phi_p'(s) phi_r'(s) ds` (1/m), row-major
    /// `MAX_MODES x MAX_MODES`; zero with linear kinematics.
    pub g: [f64; MAX_MODES * MAX_MODES],
}

/// One link (boom section) of the model.
#[derive(Debug, Clone)]
pub struct LinkModel {
    /// Name from the boom file (its 1-based number when it has none).
    pub name: String,
    /// How messages name the link: `link 2 "B"`, or `link 2` without a name
    /// ([`crate::config::LinkSpec::display_name`]).
    pub display_name: String,
    /// m.
    pub length: f64,
    /// kg, distributed mass (point masses excluded).
    pub mass: f64,
    /// N m^2.
    pub ei: f64,
    /// Number of modes `m_i`.
    pub modes: usize,
    /// Index of `alpha_i` in `z`; `q_ip` follows at `offset + p` (1-based p).
    pub offset: usize,
    /// Quadrature points and point masses.
    pub points: Vec<MassPoint>,
    /// The link tip (`x = l`, massless): where joint `i+1` sits.
    pub tip: MassPoint,
    /// `phi_p'(l)` (1/m): tip slope per unit modal coordinate, `psi = dtip . q`.
    pub tip_slope: [f64; MAX_MODES],
    /// Diagonal modal stiffness `K_pp = EI / l^3 int phi_p''^2 dxi` (N/m).
    pub stiffness: [f64; MAX_MODES],
    /// Clamped modal mass matrix `rho l int phi_p phi_r dxi` + point masses
    /// (kg), row-major `MAX_MODES x MAX_MODES`.
    pub clamped_mass: [f64; MAX_MODES * MAX_MODES],
    /// Modal damping `D_pp = 2 zeta sqrt(K_pp Mc_pp)` (N s/m).
    pub damping: [f64; MAX_MODES],
    /// Distributed-mass integral points only (for `u_i` with quadratic
    /// accuracy, see [`Model::quadrature_points`]).
    pub n_quad: usize,
    /// Mass-weighted modal integrals over [`LinkModel::points`] (the
    /// coefficients of the link-level equations of motion as polynomials in
    /// `q`, see [`crate::model::dynamics`]).
    pub integrals: LinkIntegrals,
}

/// Modal integrals of one link: the sums over its mass points `P` (weights
/// `w_P` = [`MassPoint::mass`], kg; the same Gauss points and point masses as
/// the kinetic and potential energies, model.md section 4) of the point data
/// `x` (m), `phi(x)` (1) and `G(x)` (1/m):
///
/// ```text
/// s0 = sum w,  sx = sum w x,  sxx = sum w x^2
/// sphi_a = sum w phi_a,  sxphi_a = sum w x phi_a,  spp_ab = sum w phi_a phi_b
/// sg_ab = sum w G_ab,    sxg_ab = sum w x G_ab
/// t3_abc = sum w phi_a G_bc,  t4_abcd = sum w G_ac G_bd
/// ```
///
/// With `r = [x + u, v]`, `u = -1/2 q^T G q`, `v = phi^T q` every link-level
/// sum of the equations of motion is a polynomial in `q` and `q'` with these
/// coefficients, so evaluating it costs `O(m^4)` instead of
/// `O(points * m^2)`. Matrices are row-major with stride `MAX_MODES`;
/// `t3` (`m^3`) is compact with stride `m`. `t4`, which is only ever
/// contracted with the symmetric `q q^T` and `q' q'^T`, is kept over the
/// `np = m (m + 1) / 2` index pairs `a <= b` (ordered `(0,0), (0,1), ..,
/// (1,1), ..`) in the two forms the equations use:
///
/// ```text
/// t4g[(a,c), (b,d)] = sum w G_ac G_bd           (x 2 for b != d)
/// t4h[(a,b), (c,d)] = sum w (G_ac G_bd + G_ad G_bc)   (x 1/2 for c = d)
/// ```
///
/// so that `sum_bd t4_abcd Q_bd = (t4g Q)_(a,c)` and `sum_cd t4_abcd Q_cd
/// = (t4h Q)_(a,b)` for a symmetric `Q` given by its pairs: `np^2`
/// multiply-adds each instead of `m^4`.
#[derive(Debug, Clone)]
pub struct LinkIntegrals {
    /// kg.
    pub s0: f64,
    /// kg m.
    pub sx: f64,
    /// kg m^2.
    pub sxx: f64,
    /// kg.
    pub sphi: [f64; MAX_MODES],
    /// kg m.
    pub sxphi: [f64; MAX_MODES],
    /// kg.
    pub spp: [f64; MAX_MODES * MAX_MODES],
    /// kg/m.
    pub sg: [f64; MAX_MODES * MAX_MODES],
    /// kg.
    pub sxg: [f64; MAX_MODES * MAX_MODES],
    /// kg/m, `t3[(a m + b) m + c]`.
    pub t3: Vec<f64>,
    /// Number of index pairs `a <= b`, `m (m + 1) / 2`.
    pub np: usize,
    /// kg/m^2, `t4g[p np + p']` over index pairs (see above).
    pub t4g: Vec<f64>,
    /// kg/m^2, `t4h[p np + p']` over index pairs (see above).
    pub t4h: Vec<f64>,
    /// `false` when every `G` is zero (linear and paper kinematics): the
    /// `sg, sxg, t3, t4` terms vanish and are skipped.
    pub foreshortening: bool,
}

impl LinkIntegrals {
    /// Sums over `points` for a link with `m` modes.
    pub fn new(points: &[MassPoint], m: usize) -> Self {
        let mm = MAX_MODES;
        let mut s = Self {
            s0: 0.0,
            sx: 0.0,
            sxx: 0.0,
            sphi: [0.0; MAX_MODES],
            sxphi: [0.0; MAX_MODES],
            spp: [0.0; MAX_MODES * MAX_MODES],
            sg: [0.0; MAX_MODES * MAX_MODES],
            sxg: [0.0; MAX_MODES * MAX_MODES],
            t3: vec![0.0; m * m * m],
            np: m * (m + 1) / 2,
            t4g: vec![0.0; (m * (m + 1) / 2).pow(2)],
            t4h: vec![0.0; (m * (m + 1) / 2).pow(2)],
            foreshortening: false,
        };
        let pairs: Vec<(usize, usize)> = (0..m).flat_map(|a| (a..m).map(move |b| (a, b))).collect();
        let np = s.np;
        for p in points {
            let (w, x) = (p.mass, p.x);
            s.s0 += w;
            s.sx += w * x;
            s.sxx += w * x * x;
            for a in 0..m {
                s.sphi[a] += w * p.phi[a];
                s.sxphi[a] += w * x * p.phi[a];
                for b in 0..m {
                    let g = p.g[a * mm + b];
                    s.spp[a * mm + b] += w * p.phi[a] * p.phi[b];
                    s.sg[a * mm + b] += w * g;
                    s.sxg[a * mm + b] += w * x * g;
                    if g != 0.0 {
                        s.foreshortening = true;
                    }
                    for c in 0..m {
                        s.t3[(a * m + b) * m + c] += w * p.phi[a] * p.g[b * mm + c];
                    }
                }
            }
            let g = |i: usize, j: usize| p.g[i * mm + j];
            for (i, &(a, b)) in pairs.iter().enumerate() {
                for (j, &(c, d)) in pairs.iter().enumerate() {
                    let (twice, half) = if c == d { (1.0, 0.5) } else { (2.0, 1.0) };
                    s.t4g[i * np + j] += w * g(a, b) * g(c, d) * twice;
                    s.t4h[i * np + j] += w * (g(a, c) * g(b, d) + g(a, d) * g(b, c)) * half;
                }
            }
        }
        s
    }
}

/// Gauss-Legendre nodes on `[0, 1]` and their weights.
type QuadratureRule = (Vec<f64>, Vec<f64>);

/// The constant model.
#[derive(Debug, Clone)]
pub struct Model {
    /// Links base to tip.
    pub links: Vec<LinkModel>,
    /// Number of joints (= links).
    pub n: usize,
    /// Total number of coordinates.
    pub ndof: usize,
    /// m/s^2.
    pub gravity: f64,
    /// m, joint 1.
    pub base: [f64; 2],
    /// Beam kinematics.
    pub kinematics: BeamKinematics,
    /// Closed-form potential and statics of the links (model.md 4-5).
    pub(crate) reduced: statics::Reduced,
}

impl Model {
    /// Number of Gauss points used for the distributed mass of a link with
    /// `m` modes: `10 + 4 m` (integrates the products of the mode shapes
    /// and the foreshortening integrals to round-off for these `b_p`).
    pub fn quadrature_points(m: usize) -> usize {
        10 + 4 * m
    }

    /// Build the model from a validated boom file.
    pub fn new(spec: &BoomSpec) -> crate::Result<Self> {
        if spec.links.is_empty() {
            return Err(crate::Error::input("boom", "at least one link is required"));
        }
        let inext = spec.beam_kinematics == BeamKinematics::Inextensible;
        let mut links = Vec::with_capacity(spec.links.len());
        let mut offset = 0;
        // Fine sub-quadrature for G(x) = (1/l) int_0^xi phi_p,xi phi_r,xi
        // dxi and the rule of the stiffness and clamped-mass integrals, the
        // same for every link; the mass points' rule per mode count.
        let (sx, sw) = gauss_legendre(24);
        let (kx, kw) = gauss_legendre(40);
        let mut rules: Vec<(usize, QuadratureRule)> = Vec::new();
        for (i, l) in spec.links.iter().enumerate() {
            let m = l.modes;
            if m > MAX_MODES {
                return Err(crate::Error::input(
                    "boom",
                    format!("link {}: modes = {m}, at most {MAX_MODES}", i + 1),
                ));
            }
            let modes: Vec<CantileverMode> = (1..=m).map(CantileverMode::new).collect();
            let len = l.length;
            let make_point = |x: f64, mass: f64| -> MassPoint {
                let xi = x / len;
                let mut phi = [0.0; MAX_MODES];
                let mut g = [0.0; MAX_MODES * MAX_MODES];
                for (p, md) in modes.iter().enumerate() {
                    phi[p] = md.eval(xi)[0];
                }
                if inext && xi > 0.0 {
                    for (sxk, swk) in sx.iter().zip(&sw) {
                        let t = sxk * xi;
                        let mut d = [0.0; MAX_MODES];
                        for (p, md) in modes.iter().enumerate() {
                            d[p] = md.eval(t)[1];
                        }
                        for p in 0..m {
                            for r in 0..m {
                                g[p * MAX_MODES + r] += swk * xi * d[p] * d[r] / len;
                            }
                        }
                    }
                }
                MassPoint { x, mass, phi, g }
            };
            let nq = Self::quadrature_points(m);
            let rule = match rules.iter().position(|(n, _)| *n == nq) {
                Some(k) => k,
                None => {
                    rules.push((nq, gauss_legendre(nq)));
                    rules.len() - 1
                }
            };
            let (gx, gw) = &rules[rule].1;
            let mut points: Vec<MassPoint> = gx
                .iter()
                .zip(gw)
                .map(|(&xi, &wi)| make_point(xi * len, wi * l.mass))
                .collect();
            for pm in &l.point_masses {
                points.push(make_point(pm.x, pm.mass));
            }
            let tip = make_point(len, 0.0);
            let mut tip_slope = [0.0; MAX_MODES];
            for (p, md) in modes.iter().enumerate() {
                tip_slope[p] = md.eval(1.0)[1] / len;
            }
            // Stiffness and clamped mass by quadrature of the shapes.
            let mut stiffness = [0.0; MAX_MODES];
            let mut clamped_mass = [0.0; MAX_MODES * MAX_MODES];
            for (xi, wi) in kx.iter().zip(&kw) {
                let e: Vec<[f64; 3]> = modes.iter().map(|md| md.eval(*xi)).collect();
                for p in 0..m {
                    stiffness[p] += wi * e[p][2] * e[p][2] * l.ei / len.powi(3);
                    for r in 0..m {
                        clamped_mass[p * MAX_MODES + r] += wi * l.mass * e[p][0] * e[r][0];
                    }
                }
            }
            for pm in &l.point_masses {
                let pt = make_point(pm.x, pm.mass);
                for p in 0..m {
                    for r in 0..m {
                        clamped_mass[p * MAX_MODES + r] += pm.mass * pt.phi[p] * pt.phi[r];
                    }
                }
            }
            let mut damping = [0.0; MAX_MODES];
            for p in 0..m {
                damping[p] = 2.0
                    * l.damping_ratio
                    * (stiffness[p] * clamped_mass[p * MAX_MODES + p])
                        .max(0.0)
                        .sqrt();
            }
            let integrals = LinkIntegrals::new(&points, m);
            links.push(LinkModel {
                name: if l.name.is_empty() {
                    format!("{}", i + 1)
                } else {
                    l.name.clone()
                },
                display_name: l.display_name(i),
                length: len,
                mass: l.mass,
                ei: l.ei,
                modes: m,
                offset,
                points,
                tip,
                tip_slope,
                stiffness,
                clamped_mass,
                damping,
                n_quad: nq,
                integrals,
            });
            offset += 1 + m;
        }
        let mut model = Self {
            n: links.len(),
            ndof: offset,
            links,
            gravity: spec.gravity,
            base: spec.base,
            kinematics: spec.beam_kinematics,
            reduced: statics::Reduced::empty(),
        };
        model.reduced = statics::Reduced::new(&model);
        Ok(model)
    }

    /// How messages name link `i` (0-based): `link 2 "B"`
    /// ([`LinkModel::display_name`]).
    pub fn link_name(&self, i: usize) -> &str {
        &self.links[i].display_name
    }

    /// Index of `alpha_i` (0-based joint `i`) in `z`.
    #[inline]
    pub fn alpha_index(&self, i: usize) -> usize {
        self.links[i].offset
    }

    /// Index of `q_ip` (0-based link `i`, 0-based mode `p`) in `z`.
    #[inline]
    pub fn q_index(&self, i: usize, p: usize) -> usize {
        self.links[i].offset + 1 + p
    }

    /// Number of modal coordinates in all.
    pub fn n_modal(&self) -> usize {
        self.ndof - self.n
    }

    /// Total mass of the boom including point masses (kg).
    pub fn total_mass(&self) -> f64 {
        self.links
            .iter()
            .map(|l| l.points.iter().map(|p| p.mass).sum::<f64>())
            .sum()
    }

    /// Total undeformed length (m).
    pub fn total_length(&self) -> f64 {
        self.links.iter().map(|l| l.length).sum()
    }

    /// Characteristic energy `m_total g l_total` (J) of model.md section 8
    /// (with `g` replaced by 9.81 when the boom's gravity is zero).
    pub fn characteristic_energy(&self) -> f64 {
        let g = if self.gravity > 0.0 {
            self.gravity
        } else {
            9.81
        };
        self.total_mass() * g * self.total_length()
    }

    /// `z` from joint angles and modal coordinates (`q[i]` the link's modes).
    pub fn pack(&self, alpha: &[f64], q: &[Vec<f64>]) -> Vec<f64> {
        let mut z = vec![0.0; self.ndof];
        for (i, l) in self.links.iter().enumerate() {
            z[l.offset] = alpha[i];
            for p in 0..l.modes {
                z[l.offset + 1 + p] = q.get(i).and_then(|v| v.get(p)).copied().unwrap_or(0.0);
            }
        }
        z
    }

    /// Joint angles of `z`.
    pub fn alphas(&self, z: &[f64]) -> Vec<f64> {
        self.links.iter().map(|l| z[l.offset]).collect()
    }

    /// Modal coordinates of `z`, one vector per link.
    pub fn modal(&self, z: &[f64]) -> Vec<Vec<f64>> {
        self.links
            .iter()
            .map(|l| z[l.offset + 1..l.offset + 1 + l.modes].to_vec())
            .collect()
    }

    /// True for coordinates that are joint angles.
    pub fn is_joint(&self, k: usize) -> bool {
        self.links.iter().any(|l| l.offset == k)
    }
}

/// Reusable scratch space for the algorithms (no allocation in hot loops).
#[derive(Debug, Clone)]
pub struct Workspace {
    /// Mass matrix `M(z)`, row-major `ndof x ndof`.
    pub mass: Vec<f64>,
    /// Velocity terms `h(z, z')`.
    pub h: Vec<f64>,
    /// Generalised gravity force `dU_g/dz`.
    pub grav: Vec<f64>,
    /// Accelerations from the last forward-dynamics solve.
    pub zdd: Vec<f64>,
    /// Right-hand side scratch.
    pub rhs: Vec<f64>,
    /// Cholesky factor scratch.
    pub chol: Vec<f64>,
    /// Frame Jacobians of each link (rows ox, oy, theta), `3 x ndof` per link.
    pub jac: Vec<f64>,
    /// Local link Jacobian scratch, `(3 + MAX_MODES) x ndof`.
    pub jl: Vec<f64>,
    /// Product scratch `(3 + MAX_MODES) x ndof`.
    pub tmp: Vec<f64>,
    /// Per-link frame data.
    pub frames: Vec<kinematics::Frame>,
    /// Per-link rigid inertia and wrenches of the mass-matrix assembly
    /// (`dynamics::LINK_SUMS` entries a link).
    pub(crate) links: Vec<[f64; dynamics::LINK_SUMS]>,
    /// Column twists `(v_x, v_y, w)` of the mass-matrix assembly, one a
    /// coordinate (`dynamics` module doc).
    pub(crate) twist: Vec<[f64; 3]>,
    /// Own-link coupling wrenches `(f_x, f_y, m)` of the modal columns.
    pub(crate) own: Vec<[f64; 3]>,
}

impl Workspace {
    /// Allocate for `model`.
    pub fn new(model: &Model) -> Self {
        let n = model.ndof;
        let w = 3 + MAX_MODES;
        Self {
            mass: vec![0.0; n * n],
            h: vec![0.0; n],
            grav: vec![0.0; n],
            zdd: vec![0.0; n],
            rhs: vec![0.0; n],
            chol: vec![0.0; n * n],
            jac: vec![0.0; 3 * n * model.n],
            jl: vec![0.0; w * n],
            tmp: vec![0.0; w * n],
            frames: vec![kinematics::Frame::default(); model.n + 1],
            links: vec![[0.0; dynamics::LINK_SUMS]; model.n],
            twist: vec![[0.0; 3]; n],
            own: vec![[0.0; 3]; n],
        }
    }
}
