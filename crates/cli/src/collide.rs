//! `dem collide`: one binary collision, or a sweep over the impact parameter, for any of the
//! project's contact models, in reduced units (d = m = 1; the target is a unit sphere at rest
//! or a static wall below the moving sphere).

use dem_contact::damping::restitution_from_coefficient;
use dem_contact::{ContactModel, FirstIncrement, LsdParameters, NormalDamping, Regime, TangentialOrdering};
use dem_core::Vec3;
use dem_core::collision::{CollisionOptions, ForceSample, SoftCollision, Target, collide};
use dem_integrators::{Gear, VelocityVerlet};
use serde::Serialize;
use std::f64::consts::PI;

/// Time integrator of a soft collision (`--integrator`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum IntegratorChoice {
    /// Velocity Verlet (as `dem run`'s default).
    #[default]
    VelocityVerlet,
    /// Gear's five-value predictor–corrector (velocity-dependent coefficients).
    Gear,
}

/// Contact model of a collision.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModelChoice {
    /// Linear spring–dashpot.
    Lsd,
    /// Hertz normal force with Mindlin tangential stiffness (needs --young, --poisson).
    HertzMindlin,
    /// Walton's hard-sphere operator (needs --beta0), integrated as an impulse law
    /// ([`dem_contact::ImpulseLaw`]) by the same driver as the soft models.
    Walton,
}

impl ModelChoice {
    /// Name in outputs.
    pub fn name(&self) -> &'static str {
        match self {
            ModelChoice::Lsd => "lsd",
            ModelChoice::HertzMindlin => "hertz-mindlin",
            ModelChoice::Walton => "walton",
        }
    }
}

/// A model ready to collide.
#[derive(Clone, Debug)]
pub enum BuiltModel {
    /// LSD.
    Lsd(dem_contact::LinearSpringDashpot),
    /// Hertz–Mindlin.
    HertzMindlin(dem_contact::HertzMindlin),
    /// Walton's operator as a time-driven impulse law.
    Walton(dem_contact::ImpulseLaw<dem_contact::WaltonOperator>),
}

/// What the moving sphere hits.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum TargetChoice {
    /// A unit sphere at rest below.
    Sphere,
    /// A static wall below.
    Wall,
}

/// Tangential update order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum TangentialChoice {
    /// Rotate keeping the length, then increment (default).
    Luding,
    /// LAMMPS gran/hooke/history.
    LammpsClassic,
}

/// First shear increment.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum FirstIncrementChoice {
    /// Full v_s Δt (LAMMPS).
    Full,
    /// Weighted by the overlapped fraction of the step.
    OverlapWeighted,
}

/// Model options shared by `dem collide` and `dem collide sweep`.
#[derive(Clone, Debug, clap::Args)]
pub struct ModelArgs {
    /// Contact model.
    #[arg(long, value_enum, default_value_t = ModelChoice::Lsd)]
    pub model: ModelChoice,
    /// Target of the moving sphere.
    #[arg(long, value_enum, default_value_t = TargetChoice::Sphere)]
    pub target: TargetChoice,
    /// Stiffness ratio kappa = k_t/k_n [default: 0.75; for hertz-mindlin it follows from
    /// --poisson as 2(1-nu)/(2-nu)].
    #[arg(long)]
    pub kappa: Option<f64>,
    /// Friction coefficient mu.
    #[arg(long, default_value_t = 0.5)]
    pub mu: f64,
    /// Normal stiffness k_n (m g/d).
    #[arg(long, default_value_t = 1.0e8)]
    pub kn: f64,
    /// Normal restitution e_n (the dashpot uses the target's effective mass) [default: 0.95].
    #[arg(long, conflicts_with = "damping")]
    pub en: Option<f64>,
    /// Dimensional normal dashpot c_n (force per velocity), used as given for pairs and walls.
    #[arg(long)]
    pub damping: Option<f64>,
    /// Walton's tangential restitution for sticking contacts, beta0 in [-1, 1] (no default).
    #[arg(long)]
    pub beta0: Option<f64>,
    /// Young's modulus of the particles (and the wall) for hertz-mindlin (m g/d^2).
    #[arg(long)]
    pub young: Option<f64>,
    /// Poisson ratio of the particles (and the wall) for hertz-mindlin.
    #[arg(long)]
    pub poisson: Option<f64>,
    /// Time step as t_c / N, t_c that of the contact simulated (for walton, whose collision is
    /// instantaneous, the undamped lsd time pi sqrt(m*/k_n) with --kn).
    #[arg(long, default_value_t = 200.0)]
    pub dt_over_tc: f64,
    /// Tangential update order.
    #[arg(long, value_enum, default_value_t = TangentialChoice::Luding)]
    pub tangential: TangentialChoice,
    /// First shear increment of a contact.
    #[arg(long, value_enum, default_value_t = FirstIncrementChoice::Full)]
    pub first_increment: FirstIncrementChoice,
    /// Initial gap as a fraction of |v_n| dt (0.5: contact starts half-way through a step).
    #[arg(long, default_value_t = 0.5)]
    pub gap_fraction: f64,
    /// Stick or slip phases of at most this fraction of the contact time are merged.
    #[arg(long, default_value_t = 0.01)]
    pub min_phase_fraction: f64,
    /// Normal approach speed |v_n| for the psi1, X and angle forms and for sweeps (sqrt(g d)).
    #[arg(long, default_value_t = 0.01)]
    pub speed: f64,
    /// Time integrator of soft collisions.
    #[arg(long, value_enum, default_value_t = IntegratorChoice::VelocityVerlet)]
    pub integrator: IntegratorChoice,
}

/// How the impact is specified.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Impact {
    /// ψ₁ = κ v_s/(μ v_n).
    Psi1(f64),
    /// X = (7/2) μ (1 + e_n) v_n/v_s.
    X(f64),
    /// Angle between the approach velocity and −z (degrees).
    Angle(f64),
    /// The moving sphere's velocity and angular velocity, as given.
    Velocity(Vec3, Vec3),
}

/// Largest `--dt-over-tc` (and entry of `--resolutions`): a collision takes about this many
/// steps and keeps a force sample (48 bytes) of each, so 1e6 is about 50 MB and a second.
pub const MAX_DT_OVER_TC: f64 = 1e6;

/// Smallest approach per step `v_n Δt` of a collision (d), about 45 units in the last place of
/// positions near 1 d: below it the sphere does not move and the contact never starts.
pub const MIN_STEP_MOTION: f64 = 1e-14;

/// Largest `--gap-fraction`: the approach takes about this many steps.
pub const MAX_GAP_FRACTION: f64 = 1e6;

/// Most collision steps a sweep, a comparison of models or a convergence study may plan in all
/// (a collision plans `dt-over-tc + gap-fraction + 1` steps): about 15 s at the 150 ns a step
/// takes with its force sample and regime.
pub const MAX_PLANNED_COLLISION_STEPS: f64 = 1e8;

/// Most entries of `--resolutions`.
pub const MAX_RESOLUTIONS: usize = 100;

/// Most collisions of one sweep (`--points`).
pub const MAX_POINTS: usize = 1_000_000;

/// Refuses a batch of collisions (`what`, for the message) that plans more than
/// [`MAX_PLANNED_COLLISION_STEPS`] steps in all (`planned`).
fn planned_steps_check(what: String, planned: f64) -> Result<(), CollideError> {
    if planned <= MAX_PLANNED_COLLISION_STEPS {
        Ok(())
    } else {
        Err(CollideError::Usage(format!(
            "{what} plan about {planned:.3e} collision steps, above the limit of {MAX_PLANNED_COLLISION_STEPS:e}: lower --points, --dt-over-tc or the resolutions"
        )))
    }
}

/// Errors of `dem collide`.
#[derive(Debug, thiserror::Error)]
pub enum CollideError {
    /// An option is out of range.
    #[error("--{option} = {value} is out of range: allowed {allowed}")]
    OutOfRange {
        /// Option name.
        option: &'static str,
        /// Value given.
        value: String,
        /// Allowed range.
        allowed: &'static str,
    },
    /// Options that cannot go together.
    #[error("{0}")]
    Usage(String),
    /// The collision could not be computed.
    #[error("{0}")]
    Collision(#[from] dem_core::collision::CollisionError),
    /// The model rejected a parameter.
    #[error("{0}")]
    Parameter(#[from] dem_contact::ParameterError),
}

fn range(option: &'static str, value: f64, ok: bool, allowed: &'static str) -> Result<(), CollideError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(CollideError::OutOfRange { option, value: format!("{value}"), allowed })
    }
}

impl ModelArgs {
    /// Checks every option.
    pub fn validate(&self) -> Result<(), CollideError> {
        if let Some(k) = self.kappa {
            range("kappa", k, k > 0.0, "> 0")?;
        }
        if let Some(b) = self.beta0 {
            range("beta0", b, (-1.0..=1.0).contains(&b), "-1 <= beta0 <= 1")?;
        }
        if let Some(y) = self.young {
            range("young", y, y > 0.0, "> 0")?;
        }
        if let Some(nu) = self.poisson {
            range("poisson", nu, nu > -1.0 && nu <= 0.5, "-1 < nu <= 0.5")?;
        }
        match self.model {
            ModelChoice::Walton if self.beta0.is_none() => {
                return Err(CollideError::Usage("--model walton needs --beta0 (no default)".into()));
            }
            ModelChoice::HertzMindlin if self.young.is_none() || self.poisson.is_none() => {
                return Err(CollideError::Usage("--model hertz-mindlin needs --young and --poisson".into()));
            }
            ModelChoice::HertzMindlin if self.damping.is_some() => {
                return Err(CollideError::Usage(
                    "--damping applies to lsd and walton only: hertz-mindlin's dashpot follows from --en".into(),
                ));
            }
            ModelChoice::HertzMindlin if self.kappa.is_some() => {
                return Err(CollideError::Usage(
                    "--kappa does not apply to hertz-mindlin: its stiffness ratio is 2(1-nu)/(2-nu), set by --poisson"
                        .into(),
                ));
            }
            _ => {}
        }
        range("mu", self.mu, self.mu >= 0.0, ">= 0")?;
        range("kn", self.kn, self.kn > 0.0, "> 0")?;
        if let Some(e) = self.en {
            range("en", e, e > 0.0 && e <= 1.0, "0 < e_n <= 1")?;
        }
        if let Some(c) = self.damping {
            range("damping", c, c >= 0.0, ">= 0")?;
        }
        if self.model == ModelChoice::Walton && self.integrator == IntegratorChoice::Gear {
            // Gear's corrector does not deliver a force evaluated once as (Δt/m)F: the impulse
            // would be wrong (e_n measured 1.275 for e_n = 0.95 in one test).
            return Err(CollideError::Usage(
                "--model walton runs with --integrator velocity-verlet only: its impulse law is exact for velocity Verlet's kicks, not for Gear's corrector".into(),
            ));
        }
        if self.model == ModelChoice::Walton {
            // The impulse step leaves an overlap of about v_n Δt/2, which the bodies leave at
            // e_n v_n: about 1/(2 e_n) steps with the contact open and no force.
            let e = self.nominal_restitution();
            if e > 0.0 && 0.5 / e > MAX_PLANNED_COLLISION_STEPS {
                return Err(CollideError::Usage(format!(
                    "--model walton with e_n = {e:e}: the bodies would take about 1/(2 e_n) = {:.3e} steps to leave the overlap of the impulse step, above the limit of {MAX_PLANNED_COLLISION_STEPS:e}; raise --en",
                    0.5 / e
                )));
            }
        }
        range(
            "dt-over-tc",
            self.dt_over_tc,
            (5.0..=MAX_DT_OVER_TC).contains(&self.dt_over_tc),
            "5 to 1e6 (a collision records about dt-over-tc force samples of 48 bytes)",
        )?;
        range(
            "gap-fraction",
            self.gap_fraction,
            (0.0..=MAX_GAP_FRACTION).contains(&self.gap_fraction),
            "0 to 1e6 (steps of approach before the contact)",
        )?;
        range(
            "min-phase-fraction",
            self.min_phase_fraction,
            (0.0..0.5).contains(&self.min_phase_fraction),
            "0 <= f < 0.5",
        )?;
        range("speed", self.speed, self.speed > 0.0, "> 0")?;
        Ok(())
    }

    /// Steps one collision plans: about `dt_over_tc` in contact, `gap_fraction` approaching,
    /// and one to separate.
    pub fn steps_per_collision(&self) -> f64 {
        self.dt_over_tc + self.gap_fraction + 1.0
    }

    /// The stiffness ratio used in ψ₁: `--kappa` (0.75 by default), or 2(1−ν)/(2−ν) for
    /// Hertz–Mindlin (docs/physics.md §3, §6).
    pub fn kappa(&self) -> f64 {
        match (self.model, self.poisson) {
            (ModelChoice::HertzMindlin, Some(nu)) => 2.0 * (1.0 - nu) / (2.0 - nu),
            _ => self.kappa.unwrap_or(0.75),
        }
    }

    /// Builds the model.
    pub fn build(&self) -> Result<BuiltModel, CollideError> {
        Ok(match self.model {
            ModelChoice::Lsd => BuiltModel::Lsd(self.lsd()?),
            ModelChoice::HertzMindlin => {
                let material = dem_contact::hertz::ElasticMaterial {
                    youngs_modulus: self.young.unwrap_or(f64::NAN),
                    poisson_ratio: self.poisson.unwrap_or(f64::NAN),
                };
                let mut p = dem_contact::HertzMindlinParameters::from_materials(
                    material,
                    material,
                    self.nominal_restitution(),
                    self.mu,
                );
                p.ordering = self.ordering();
                p.first_increment = self.first_increment();
                BuiltModel::HertzMindlin(p.build()?)
            }
            ModelChoice::Walton => {
                let operator = dem_contact::WaltonOperator::new(
                    self.nominal_restitution(),
                    self.beta0.unwrap_or(f64::NAN),
                    self.mu,
                )?;
                BuiltModel::Walton(dem_contact::ImpulseLaw::new(operator, self.walton_contact_time())?)
            }
        })
    }

    fn ordering(&self) -> TangentialOrdering {
        match self.tangential {
            TangentialChoice::Luding => TangentialOrdering::Luding,
            TangentialChoice::LammpsClassic => TangentialOrdering::LammpsClassic,
        }
    }

    fn first_increment(&self) -> FirstIncrement {
        match self.first_increment {
            FirstIncrementChoice::Full => FirstIncrement::Full,
            FirstIncrementChoice::OverlapWeighted => FirstIncrement::OverlapWeighted,
        }
    }

    /// Effective mass of the contact simulated (m = 1 spheres): 1/2 for a pair, 1 for a wall.
    pub fn effective_mass(&self) -> f64 {
        match self.target {
            TargetChoice::Sphere => 0.5,
            TargetChoice::Wall => 1.0,
        }
    }

    /// The contact time (τ) whose `--dt-over-tc`-th part is Walton's time step: the undamped
    /// linear spring's `π √(m*/k_n)` for the target's `m*`, the time step a soft collision
    /// with this `--kn` would have. Walton's result does not depend on it (gravity-free binary
    /// collision, [`dem_contact::impulse`]); it only places the collision on a time grid.
    pub fn walton_contact_time(&self) -> f64 {
        PI * (self.effective_mass() / self.kn).sqrt()
    }

    /// The nominal restitution the quantities use: `--en`, or the restitution that `--damping`
    /// gives for the target (docs/physics.md §1.1), or 0.95.
    pub fn nominal_restitution(&self) -> f64 {
        match (self.en, self.damping) {
            (Some(e), _) => e,
            (None, Some(c)) => restitution_from_coefficient(self.kn, c, self.effective_mass()),
            (None, None) => 0.95,
        }
    }

    fn lsd(&self) -> Result<dem_contact::LinearSpringDashpot, CollideError> {
        let damping = match self.damping {
            Some(c) => NormalDamping::Coefficient(c),
            None => NormalDamping::Restitution(self.en.unwrap_or(0.95)),
        };
        let mut p = LsdParameters::paper();
        p.normal_stiffness = self.kn;
        p.normal_damping = damping;
        p.stiffness_ratio = self.kappa();
        p.friction = self.mu;
        p.ordering = self.ordering();
        p.first_increment = self.first_increment();
        Ok(p.build()?)
    }

    /// Moving-sphere velocity and angular velocity for `impact`.
    pub fn impact_velocity(&self, impact: Impact) -> Result<(Vec3, Vec3), CollideError> {
        let v_n = self.speed;
        let v_s = match impact {
            Impact::Psi1(psi1) => {
                range("psi1", psi1, psi1 > 0.0, "> 0")?;
                if self.mu == 0.0 {
                    return Err(CollideError::Usage("--psi1 needs --mu > 0 (psi1 = kappa v_s/(mu v_n))".into()));
                }
                psi1 * self.mu * v_n / self.kappa()
            }
            Impact::X(x) => {
                range("x", x, x > 0.0, "> 0")?;
                if self.mu == 0.0 {
                    return Err(CollideError::Usage("--x needs --mu > 0 (X = 3.5 mu (1+e) v_n/v_s)".into()));
                }
                3.5 * self.mu * (1.0 + self.nominal_restitution()) * v_n / x
            }
            Impact::Angle(deg) => {
                range("impact-angle", deg, (0.0..90.0).contains(&deg), "0 <= degrees < 90")?;
                v_n * (deg * PI / 180.0).tan()
            }
            Impact::Velocity(v, w) => {
                if !(v.iter().chain(w.iter()).all(|c| c.is_finite())) {
                    return Err(CollideError::Usage("--velocity and --angular-velocity must be finite".into()));
                }
                if v.z >= 0.0 {
                    return Err(CollideError::OutOfRange {
                        option: "velocity",
                        value: format!("{},{},{}", v.x, v.y, v.z),
                        allowed: "a negative z component (the target is below the moving sphere)",
                    });
                }
                return Ok((v, w));
            }
        };
        Ok((Vec3::new(v_s, 0.0, -v_n), Vec3::zeros()))
    }
}

/// The `--json` object of one collision.
#[derive(Clone, Debug, Serialize)]
pub struct CollideReport {
    /// Model name.
    pub model: &'static str,
    /// `sphere` or `wall`.
    pub target: TargetChoice,
    /// Tangential restitution β.
    pub beta: f64,
    /// ψ₁.
    pub psi1: f64,
    /// ψ₂ = −βψ₁.
    pub psi2: f64,
    /// X with the nominal e_n.
    pub x: f64,
    /// Regime.
    pub regime: Regime,
    /// |v_n| before.
    pub v_n: f64,
    /// |pre-collision slip|.
    pub v_s: f64,
    /// Post-collision slip on the pre-collision slip direction (signed): β = −v_s_post/v_s.
    pub v_s_post: f64,
    /// |tangential velocity of the moving sphere's centre| after.
    pub v_t_post: f64,
    /// |R n × ω| of the moving sphere after.
    pub spin_post: f64,
    /// Measured normal restitution.
    pub e_n_measured: f64,
    /// Nominal e_n used in X.
    pub e_n_nominal: f64,
    /// Contact duration from interpolated overlap zero crossings (τ); 0 for walton, whose
    /// collision is instantaneous (the overlap its impulse law leaves lasts about a step).
    pub contact_time: f64,
    /// Time step (τ) of the collision's integration.
    pub dt: f64,
}

fn report(args: &ModelArgs, collision: &SoftCollision, regime: Regime) -> CollideReport {
    let e = args.nominal_restitution();
    let q = collision.quantities(args.kappa(), args.mu, e);
    let n = collision.normal;
    let moving = collision.after.0;
    let v_t = moving.velocity - moving.velocity.dot(&n) * n;
    CollideReport {
        model: args.model.name(),
        target: args.target,
        beta: q.beta,
        psi1: q.psi1,
        psi2: q.psi2,
        x: q.x,
        regime,
        v_n: q.v_n,
        v_s: q.v_s,
        v_s_post: q.v_s_post,
        v_t_post: v_t.norm(),
        spin_post: (moving.radius * n.cross(&moving.angular_velocity)).norm(),
        e_n_measured: q.e_n_measured,
        e_n_nominal: e,
        contact_time: collision.contact_time,
        dt: collision.dt,
    }
}

fn soft<M: ContactModel>(
    model: &M,
    args: &ModelArgs,
    velocity: Vec3,
    angular_velocity: Vec3,
    history: bool,
) -> Result<SoftCollision, CollideError> {
    let (target, m_eff, r_eff) = match args.target {
        TargetChoice::Sphere => (Target::sphere_at_rest(0.5, 1.0), 0.5, 0.25),
        TargetChoice::Wall => (Target::Wall, 1.0, 0.5),
    };
    let v_n = -velocity.z;
    let t_c = model.contact_time(m_eff, r_eff, v_n);
    if !(t_c.is_finite() && t_c > 0.0) {
        return Err(CollideError::Usage(format!("the contact has no finite duration (t_c = {t_c}): it is overdamped")));
    }
    // An approach too slow for double precision at unit positions never closes the gap (the
    // sphere does not move within a step) and would run to max_steps.
    let motion = v_n * t_c / args.dt_over_tc;
    if motion.is_nan() || motion < MIN_STEP_MOTION {
        return Err(CollideError::Usage(format!(
            "the approach speed {v_n:e} sqrt(g d) moves the sphere {motion:e} d a step at t_c/{} (t_c = {t_c:e}), below the {MIN_STEP_MOTION:e} d that positions near 1 d resolve: the contact would never start; raise --speed (or the z component of --velocity) or lower --dt-over-tc",
            args.dt_over_tc
        )));
    }
    let mut options = CollisionOptions::new(t_c / args.dt_over_tc);
    options.gap_fraction = args.gap_fraction;
    options.record_history = history;
    options.friction = args.mu;
    options.max_steps = (1000.0 * args.dt_over_tc) as u64 + 1000;
    Ok(match args.integrator {
        IntegratorChoice::VelocityVerlet => {
            collide(model, &VelocityVerlet, 0.5, 1.0, velocity, angular_velocity, target, &options)?
        }
        IntegratorChoice::Gear => {
            collide(model, &Gear::default(), 0.5, 1.0, velocity, angular_velocity, target, &options)?
        }
    })
}

/// Walton's regime from an impulse law's force history: the operator's branch (sliding or
/// sticking) in the one step with a force.
fn impulse_regime(history: &[ForceSample]) -> Regime {
    let struck = history.iter().find(|h| h.normal_force != 0.0 || h.tangential_force != 0.0);
    if struck.is_some_and(|h| h.sliding) { Regime::Sliding } else { Regime::Sticking }
}

/// Runs one collision of a built model.
fn run_model(
    model: &BuiltModel,
    args: &ModelArgs,
    velocity: Vec3,
    angular_velocity: Vec3,
) -> Result<(CollideReport, Vec<ForceSample>), CollideError> {
    let (collision, regime) = match model {
        BuiltModel::Lsd(m) => {
            let c = soft(m, args, velocity, angular_velocity, true)?;
            let r = c.regime(args.min_phase_fraction);
            (c, r)
        }
        BuiltModel::HertzMindlin(m) => {
            let c = soft(m, args, velocity, angular_velocity, true)?;
            let r = c.regime(args.min_phase_fraction);
            (c, r)
        }
        BuiltModel::Walton(law) => {
            let mut c = soft(law, args, velocity, angular_velocity, true)?;
            // Instantaneous: the zero crossings bracket only the overlap left by the impulse.
            c.contact_time = 0.0;
            let r = impulse_regime(&c.history);
            (c, r)
        }
    };
    Ok((report(args, &collision, regime), collision.history))
}

/// One collision: the report and the force history (for walton, the impulse step with force
/// `J/Δt`, then zeros until the bodies are apart).
pub fn collide_once(args: &ModelArgs, impact: Impact) -> Result<(CollideReport, Vec<ForceSample>), CollideError> {
    args.validate()?;
    let (v, w) = args.impact_velocity(impact)?;
    run_model(&args.build()?, args, v, w)
}

/// `points` collisions at log-spaced X in `[x_min, x_max]`.
pub fn sweep(args: &ModelArgs, x_min: f64, x_max: f64, points: usize) -> Result<Vec<CollideReport>, CollideError> {
    args.validate()?;
    range("x-min", x_min, x_min > 0.0, "> 0")?;
    range("x-max", x_max, x_max >= x_min, ">= x-min")?;
    check_points(points)?;
    planned_steps_check(
        format!("--points = {points} collisions at --dt-over-tc = {}", args.dt_over_tc),
        points as f64 * args.steps_per_collision(),
    )?;
    let model = args.build()?;
    (0..points)
        .map(|k| {
            let f = if points == 1 { 0.0 } else { k as f64 / (points - 1) as f64 };
            let x = x_min * (x_max / x_min).powf(f);
            let (v, w) = args.impact_velocity(Impact::X(x))?;
            Ok(run_model(&model, args, v, w)?.0)
        })
        .collect()
}

fn check_points(points: usize) -> Result<(), CollideError> {
    if points == 0 || points > MAX_POINTS {
        return Err(CollideError::OutOfRange { option: "points", value: points.to_string(), allowed: "1 to 1000000" });
    }
    Ok(())
}

/// A sweep for each model of `models` (the other options shared; Hertz–Mindlin takes its
/// stiffness ratio from `--poisson`, so a `--kappa` given for the others is not passed to it).
pub fn sweep_compare(
    args: &ModelArgs,
    models: &[ModelChoice],
    x_min: f64,
    x_max: f64,
    points: usize,
) -> Result<Vec<CollideReport>, CollideError> {
    check_points(points)?;
    planned_steps_check(
        format!("{} models x --points = {points} collisions at --dt-over-tc = {}", models.len(), args.dt_over_tc),
        models.len() as f64 * points as f64 * args.steps_per_collision(),
    )?;
    let mut rows = Vec::new();
    for &model in models {
        let mut a = args.clone();
        a.model = model;
        if model == ModelChoice::HertzMindlin {
            a.kappa = None;
        }
        rows.extend(sweep(&a, x_min, x_max, points)?);
    }
    Ok(rows)
}

/// The history CSV: `t,overlap,f_n,f_t,mu_f_n,slipping`.
pub fn history_csv(history: &[ForceSample]) -> String {
    let mut s = String::from("t,overlap,f_n,f_t,mu_f_n,slipping\n");
    for h in history {
        s.push_str(&format!(
            "{},{},{},{},{},{}\n",
            h.time, h.overlap, h.normal_force, h.tangential_force, h.friction_limit, h.sliding as u8
        ));
    }
    s
}

/// The sweep CSV: `x,psi1,psi2,beta,regime,e_n_measured` (and `model` first when comparing).
pub fn sweep_csv(rows: &[CollideReport], with_model: bool) -> String {
    let mut s = String::from(if with_model {
        "model,x,psi1,psi2,beta,regime,e_n_measured\n"
    } else {
        "x,psi1,psi2,beta,regime,e_n_measured\n"
    });
    for r in rows {
        if with_model {
            s.push_str(r.model);
            s.push(',');
        }
        s.push_str(&format!("{},{},{},{},{},{}\n", r.x, r.psi1, r.psi2, r.beta, r.regime, r.e_n_measured));
    }
    s
}

use dem_analysis::theory::{RegimeTheory as Theory, log_space};

/// Draws `<stem>_beta_x` and `<stem>_psi2_psi1` (PNG and SVG) next to the sweep CSV `csv`, with
/// Walton's sliding line, the Maw boundaries ψ₁ = 1 and ψ₁ = 4χ − 1, and for κ = 2/7 the
/// closed form of docs/physics.md §5.2. Returns the files written.
pub fn write_sweep_figures(
    rows: &[CollideReport],
    args: &ModelArgs,
    csv: &std::path::Path,
) -> Result<Vec<std::path::PathBuf>, dem_analysis::plot::PlotError> {
    use dem_analysis::plot::{Figure, LegendPosition, Series, write_figure};
    let theory = Theory { kappa: args.kappa(), e: args.nominal_restitution() };
    let stem = csv.with_extension("");
    let stem_name = stem.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let mut models: Vec<&'static str> = Vec::new();
    for r in rows {
        if !models.contains(&r.model) {
            models.push(r.model);
        }
    }
    let (x_lo, x_hi) = rows.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), r| (lo.min(r.x), hi.max(r.x)));
    if rows.is_empty() || !(x_lo > 0.0 && x_hi.is_finite()) {
        return Ok(Vec::new());
    }
    let xs = log_space(x_lo, x_hi.max(x_lo * 1.0001), 400);

    let mut beta = Vec::new();
    let mut psi = Vec::new();
    for (k, model) in models.iter().enumerate() {
        let of = rows.iter().filter(|r| r.model == *model);
        beta.push(Series::markers(*model, of.clone().map(|r| (r.x, r.beta)).collect()).with_color(k));
        psi.push(Series::markers(*model, of.map(|r| (r.psi1, r.psi2)).collect()).with_color(k));
    }
    // Walton's sliding line β = −1 + X, shown where it is below 1.
    beta.push(
        Series::dashed("sliding: beta = -1 + X", xs.iter().filter(|&&x| x <= 2.0).map(|&x| (x, -1.0 + x)).collect())
            .with_color(7),
    );
    // The gross-sliding line ψ₂ = ψ₁ − 2χ(1 + e) where sliding persists.
    let psi_lo = rows.iter().map(|r| r.psi1).fold(f64::INFINITY, f64::min);
    let psi_hi = rows.iter().map(|r| r.psi1).fold(0.0, f64::max);
    let start = theory.gross_sliding_boundary().unwrap_or(1.0).max(psi_lo);
    if psi_hi > start {
        let shift = 2.0 * theory.chi() * (1.0 + theory.e);
        psi.push(
            Series::dashed(
                "gross sliding: psi2 = psi1 - 2 chi (1+e)",
                log_space(start, psi_hi, 200).into_iter().map(|p| (p, p - shift)).collect(),
            )
            .with_color(7),
        );
    }
    if theory.is_two_sevenths() {
        let closed = Theory::two_sevenths_beta;
        beta.push(
            Series::line(
                "kappa = 2/7, e = 1 closed form",
                xs.iter().map(|&x| (x, closed(theory.x_of_psi1(x)))).collect(),
            )
            .with_color(8),
        );
        psi.push(
            Series::line(
                "kappa = 2/7, e = 1 closed form",
                log_space(psi_lo.max(1e-3), psi_hi.max(psi_lo * 1.0001), 200)
                    .into_iter()
                    .map(|p| (p, -closed(p) * p))
                    .collect(),
            )
            .with_color(8),
        );
    }
    let mut beta_lines = vec![(theory.x_of_psi1(1.0), "psi1 = 1".to_string())];
    let mut psi_lines = vec![(1.0, "psi1 = 1".to_string())];
    if let Some(b) = theory.gross_sliding_boundary() {
        beta_lines.push((theory.x_of_psi1(b), "psi1 = 4 chi - 1".to_string()));
        psi_lines.push((b, "psi1 = 4 chi - 1".to_string()));
    }
    let caption = format!(
        "kappa {:.3}, mu {}, e_n {:.3}, {}",
        theory.kappa,
        args.mu,
        theory.e,
        match args.target {
            TargetChoice::Sphere => "sphere",
            TargetChoice::Wall => "wall",
        }
    );
    let beta_fig = Figure {
        title: format!("beta against X: {caption}"),
        x_label: "X = 3.5 mu (1 + e_n) v_n / v_s".into(),
        y_label: "beta".into(),
        log_x: true,
        y_range: Some((-1.05, 1.05)),
        series: beta,
        vertical_lines: beta_lines,
        legend: LegendPosition::LowerRight,
        ..Figure::default()
    };
    let psi_fig = Figure {
        title: format!("psi2 against psi1: {caption}"),
        x_label: "psi1 = kappa v_s / (mu v_n)".into(),
        y_label: "psi2 = -beta psi1".into(),
        log_x: true,
        series: psi,
        vertical_lines: psi_lines,
        legend: LegendPosition::UpperLeft,
        ..Figure::default()
    };
    let mut written = Vec::new();
    for (fig, suffix) in [(beta_fig, "_beta_x"), (psi_fig, "_psi2_psi1")] {
        let path = stem.with_file_name(format!("{stem_name}{suffix}"));
        let (png, svg) = write_figure(&fig, &path)?;
        written.push(png);
        written.push(svg);
    }
    Ok(written)
}

impl FirstIncrementChoice {
    /// Name in outputs: `full` or `overlap-weighted`.
    pub fn name(&self) -> &'static str {
        match self {
            FirstIncrementChoice::Full => "full",
            FirstIncrementChoice::OverlapWeighted => "overlap-weighted",
        }
    }
}

/// One collision of a time-step convergence study.
#[derive(Clone, Debug)]
pub struct ConvergenceRow {
    /// First shear increment used.
    pub first_increment: FirstIncrementChoice,
    /// Time step as `t_c/N`: this is N.
    pub dt_over_tc: f64,
    /// The collision.
    pub report: CollideReport,
}

/// Largest change of β between two resolutions of a convergence study, for one first-increment
/// option, over the points with `X ≤ x_limit`.
#[derive(Clone, Debug, Serialize)]
pub struct ConvergenceChange {
    /// `full` or `overlap-weighted`.
    pub first_increment: &'static str,
    /// Coarser resolution N (Δt = t_c/N).
    pub coarse: f64,
    /// Finer resolution N.
    pub fine: f64,
    /// The X range's upper end (dimensionless).
    pub x_limit: f64,
    /// max |β(t_c/coarse) − β(t_c/fine)| over the sweep points with X ≤ x_limit.
    pub max_beta_change: f64,
    /// The X at which it occurs.
    pub at_x: f64,
}

/// β(X) sweeps (the paper's appendix B) at each resolution `t_c/N` of `resolutions`, for both
/// first-increment options (docs/physics.md §5.3), with the other options of `args`. Soft models only.
pub fn convergence(
    args: &ModelArgs,
    x_min: f64,
    x_max: f64,
    points: usize,
    resolutions: &[f64],
) -> Result<Vec<ConvergenceRow>, CollideError> {
    if args.model == ModelChoice::Walton {
        return Err(CollideError::OutOfRange {
            option: "model",
            value: "walton".into(),
            allowed: "a soft model (lsd, hertz-mindlin): Walton's operator has no time step",
        });
    }
    if resolutions.is_empty() {
        return Err(CollideError::OutOfRange {
            option: "resolutions",
            value: "(empty)".into(),
            allowed: "a comma-separated list of N >= 5",
        });
    }
    if resolutions.len() > MAX_RESOLUTIONS {
        return Err(CollideError::OutOfRange {
            option: "resolutions",
            value: format!("({} entries)", resolutions.len()),
            allowed: "at most 100 entries",
        });
    }
    for &n in resolutions {
        range("resolutions", n, (5.0..=MAX_DT_OVER_TC).contains(&n), "entries N from 5 to 1e6 (dt = t_c/N)")?;
    }
    check_points(points)?;
    // The other options, as each sweep will check them (its --dt-over-tc is a resolution's).
    let mut first = args.clone();
    first.dt_over_tc = resolutions[0];
    first.validate()?;
    let steps: f64 = resolutions.iter().map(|&n| n + args.gap_fraction + 1.0).sum();
    planned_steps_check(
        format!("2 first increments x --points = {points} collisions x {} resolutions", resolutions.len()),
        2.0 * points as f64 * steps,
    )?;
    let mut rows = Vec::new();
    for first_increment in [FirstIncrementChoice::Full, FirstIncrementChoice::OverlapWeighted] {
        for &n in resolutions {
            let mut a = args.clone();
            a.first_increment = first_increment;
            a.dt_over_tc = n;
            for report in sweep(&a, x_min, x_max, points)? {
                rows.push(ConvergenceRow { first_increment, dt_over_tc: n, report });
            }
        }
    }
    Ok(rows)
}

/// For each first-increment option and each consecutive pair of resolutions, the largest change
/// of β over the sweep points with X ≤ `x_limit` (points are matched by their index in the sweep,
/// which puts them at the same X).
pub fn convergence_changes(rows: &[ConvergenceRow], x_limit: f64) -> Vec<ConvergenceChange> {
    let mut changes = Vec::new();
    for option in [FirstIncrementChoice::Full, FirstIncrementChoice::OverlapWeighted] {
        let mut resolutions: Vec<f64> = Vec::new();
        for r in rows.iter().filter(|r| r.first_increment == option) {
            if !resolutions.contains(&r.dt_over_tc) {
                resolutions.push(r.dt_over_tc);
            }
        }
        for pair in resolutions.windows(2) {
            let sweep_at = |n: f64| -> Vec<&CollideReport> {
                rows.iter().filter(|r| r.first_increment == option && r.dt_over_tc == n).map(|r| &r.report).collect()
            };
            let (coarse, fine) = (sweep_at(pair[0]), sweep_at(pair[1]));
            let (mut worst, mut at_x) = (0.0f64, f64::NAN);
            for (a, b) in coarse.iter().zip(&fine) {
                let d = (a.beta - b.beta).abs();
                if a.x <= x_limit * (1.0 + 1e-12) && d >= worst {
                    worst = d;
                    at_x = a.x;
                }
            }
            changes.push(ConvergenceChange {
                first_increment: option.name(),
                coarse: pair[0],
                fine: pair[1],
                x_limit,
                max_beta_change: worst,
                at_x,
            });
        }
    }
    changes
}

/// The convergence CSV: `first_increment,dt_over_tc,x,psi1,psi2,beta,regime,e_n_measured`.
pub fn convergence_csv(rows: &[ConvergenceRow]) -> String {
    let mut s = String::from("first_increment,dt_over_tc,x,psi1,psi2,beta,regime,e_n_measured\n");
    for r in rows {
        let c = &r.report;
        s.push_str(&format!(
            "{},{},{},{},{},{},{},{}\n",
            r.first_increment.name(),
            r.dt_over_tc,
            c.x,
            c.psi1,
            c.psi2,
            c.beta,
            c.regime,
            c.e_n_measured
        ));
    }
    s
}

/// Draws `convergence_full` and `convergence_overlap_weighted` (PNG and SVG) in `dir`: β against
/// X, one line per resolution, with Walton's sliding line. Returns the files written.
pub fn write_convergence_figures(
    rows: &[ConvergenceRow],
    args: &ModelArgs,
    dir: &std::path::Path,
) -> Result<Vec<std::path::PathBuf>, dem_analysis::plot::PlotError> {
    use dem_analysis::plot::{Figure, LegendPosition, Series, write_figure};
    let mut written = Vec::new();
    for (option, file) in [
        (FirstIncrementChoice::Full, "convergence_full"),
        (FirstIncrementChoice::OverlapWeighted, "convergence_overlap_weighted"),
    ] {
        let mut series = Vec::new();
        let mut resolutions: Vec<f64> = Vec::new();
        for r in rows.iter().filter(|r| r.first_increment == option) {
            if !resolutions.contains(&r.dt_over_tc) {
                resolutions.push(r.dt_over_tc);
            }
        }
        for (k, &n) in resolutions.iter().enumerate() {
            let points = rows
                .iter()
                .filter(|r| r.first_increment == option && r.dt_over_tc == n)
                .map(|r| (r.report.x, r.report.beta))
                .collect();
            series.push(Series::line(format!("dt = t_c/{n}"), points).with_color(k));
        }
        let x_hi = rows.iter().map(|r| r.report.x).fold(0.0, f64::max);
        let x_lo = rows.iter().map(|r| r.report.x).fold(f64::INFINITY, f64::min);
        if !(x_lo > 0.0 && x_hi > x_lo) {
            continue;
        }
        series.push(
            Series::dashed(
                "sliding: beta = -1 + X",
                log_space(x_lo, x_hi.min(2.0).max(x_lo * 1.0001), 200).into_iter().map(|x| (x, x - 1.0)).collect(),
            )
            .with_color(7),
        );
        let fig = Figure {
            title: format!(
                "first increment {}: kappa {:.3}, mu {}, e_n {:.3}, {}",
                option.name(),
                args.kappa(),
                args.mu,
                args.nominal_restitution(),
                match args.target {
                    TargetChoice::Sphere => "sphere",
                    TargetChoice::Wall => "wall",
                }
            ),
            x_label: "X = 3.5 mu (1 + e_n) v_n / v_s".into(),
            y_label: "beta".into(),
            log_x: true,
            y_range: Some((-1.05, 1.05)),
            series,
            legend: LegendPosition::LowerRight,
            ..Figure::default()
        };
        let (png, svg) = write_figure(&fig, &dir.join(file))?;
        written.push(png);
        written.push(svg);
    }
    Ok(written)
}
