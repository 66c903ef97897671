//! The E8/E9/E10 methods (PROTOCOL §4): which control and which proposal each one freezes,
//! from the state it is allowed to see. None of them sees the exact reference.
//!
//! Two families: *memory* methods (E8/E9 and E10's v2 guard) keep every term in the sampling
//! problem and use stored values only as fallible controls; *certified* methods (E10) delete
//! terms whose stored fact is exact by a validity rule and sample only the unresolved rest.

use datagen::scene::luminance;

use crate::Rgb;
use crate::certificate::Rule;
use crate::memory::{Record, ScreenHistory, WorldMemory, key};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// h = 0, q ∝ lum(b).
    RawImportance,
    /// h = b p (the neural prior), q ∝ lum(b).
    NeuralCv,
    /// h = b v if observed in the previous frame, else b p.
    ScreenCv,
    /// h = b v if ever observed, else b p_const.
    ConstantWorldCv,
    /// h = b v if ever observed, else b p.
    WorldCv,
    /// As world CV; q = 0.9 q_value + 0.1 uniform, q_value ∝ lum(b) on terms without a trusted
    /// record (q_base when none remain).
    ActiveWorldCv,
    /// Output H of the world-CV control, no rays.
    WorldPlugIn,
    /// As active, plus the guard: a fresh sample contradicting a trusted record revokes the
    /// trust epoch before the next batch (E10's "v2 guard").
    GuardedActive,
    /// Facts exact while no sphere has changed since they were made (the whole cache is
    /// invalidated on any change), else b p; sequential elimination.
    GlobalReset,
    /// Certified terms exact (C3, global path ledger), else b p; C1: 2 iid draws from the
    /// proposal restricted to the unresolved terms.
    CertificateIid,
    /// As certificate iid with C2 sequential elimination.
    CertificateElimination,
    /// As certificate elimination with the per-sphere dependency ledger.
    CertificateEliminationPerSphere,
    /// As certificate elimination with the snapshot-distance rule.
    CertificateEliminationSnapshot,
    /// As certificate elimination with the constant prior p_const (control and proposal).
    ConstantPriorCertificates,
    /// Negative control: every old observation treated as exact, no validity check.
    UnsafeElimination,
    /// As certificate elimination; an unresolved term with an expired fact takes its control
    /// from the counterfactual head (prior features plus the fact's bit, clearance and the
    /// motion since), others from the prior.
    CertificateEliminationCf,
}

/// Which stored facts a certified method treats as exact.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Support {
    /// Valid by a C3 rule.
    Certificates(Rule),
    /// Made at the current geometry (the cache is dropped whenever any sphere changes).
    Reset,
    /// Every fact ever made (unsound: the negative control).
    Unsafe,
}

/// Proposal shaping floor over unresolved terms: `w_j = lum(b_j) max(sqrt(p_j (1 - p_j)), 0.1)`.
/// `sqrt(p (1 - p))` is the residual scale `E|v - p|²^½` the prior expects; the floor keeps
/// every unresolved term at least a fifth of the maximal relative mass, so a confidently wrong
/// prior costs variance, never bias.
pub const SHAPING_FLOOR: f64 = 0.1;

/// The prior-dependent factor of the shaped proposal, `max(sqrt(p (1 - p)), floor)`: a
/// function of the prior alone, so it is computed with the prior, not in the batch.
pub fn residual_scale(p: f64) -> f64 {
    (p * (1.0 - p)).max(0.0).sqrt().max(SHAPING_FLOOR)
}

/// Shaped proposal weight of an unresolved term.
pub fn shaped_weight(b: Rgb, p: f64) -> f64 {
    luminance(b) * residual_scale(p)
}

/// What a method is: the choices the frame runner acts on, composed. The runner reads these
/// fields and never names a method, so a new method is a new row of this module's private
/// `TABLE` (what [`Method::spec`] reads).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MethodSpec {
    /// What the method keeps between frames, and how far it believes it.
    pub memory: Memory,
    /// The visibility guess of a term its memory does not settle (control `h = b vhat`).
    pub control: ControlSource,
    /// Where the rays go.
    pub proposal: Proposal,
    /// How many rays and how they are drawn.
    pub sampler: Sampler,
}

/// What a method remembers between frames. Every method keeps a screen history and a world
/// memory; only the one named here is read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Memory {
    /// Nothing: each frame starts from the guess.
    None,
    /// The previous frame's observation of the same term.
    Screen,
    /// Every observation ever made, trusted within the current trust epoch; with `guard`, a
    /// fresh sample that contradicts a trusted record revokes the epoch before the next batch.
    World { guard: bool },
    /// Stored facts of traced terms: those the support makes exact leave the sampling problem
    /// (the certified family).
    Facts(Support),
}

/// Where a control's visibility guesses `vhat` come from (control `h = b vhat`). One type for
/// every place a control is made: a method's guess for the terms its memory does not settle
/// (`W = ()`: the run supplies the networks), the controls prepared ahead of a frame
/// ([`crate::ahead`], §11) and the transfer study's budgeted controls ([`crate::transfer`]),
/// where `W` is the network evaluated. Each consumer takes the sources that make sense to it
/// and refuses the others with [`UnsupportedControl`] (a method's spec: [`MethodSpec::check`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ControlSource<W = ()> {
    /// `vhat = 0` (no control).
    Zero,
    /// `p_const`, the training set's mean visibility (the consumer is given its value).
    Constant,
    /// The 16-feature neural prior at the geometry the consumer knows: the frame's for a
    /// method and the transfer study, frame t's (stale) for a control prepared ahead.
    Prior(W),
    /// The counterfactual head for a term whose fact has expired (prior features plus the
    /// fact's bit, clearance and the motion since), the prior otherwise. Reads facts' margins.
    Counterfactual(W),
    /// A causal future student (the prior's features at t, displacements t-1 -> t, horizon).
    Student(W),
    /// The privileged future teacher (causal features plus the sphere state at t + tau): a
    /// reference, not a method.
    Teacher(W),
}

impl<W> ControlSource<W> {
    /// What kind of source it is, without its network.
    pub fn kind(&self) -> ControlSource {
        match self {
            ControlSource::Zero => ControlSource::Zero,
            ControlSource::Constant => ControlSource::Constant,
            ControlSource::Prior(_) => ControlSource::Prior(()),
            ControlSource::Counterfactual(_) => ControlSource::Counterfactual(()),
            ControlSource::Student(_) => ControlSource::Student(()),
            ControlSource::Teacher(_) => ControlSource::Teacher(()),
        }
    }
    pub fn name(&self) -> &'static str {
        match self {
            ControlSource::Zero => "zero",
            ControlSource::Constant => "constant",
            ControlSource::Prior(_) => "prior",
            ControlSource::Counterfactual(_) => "counterfactual head",
            ControlSource::Student(_) => "future student",
            ControlSource::Teacher(_) => "future teacher",
        }
    }
    /// `Ok` if `self` is among the kinds `study` takes.
    pub fn supported_by(&self, study: &'static str, takes: &[ControlSource]) -> Result<(), UnsupportedControl> {
        if takes.contains(&self.kind()) {
            return Ok(());
        }
        Err(UnsupportedControl {
            study,
            control: self.name(),
            takes: takes.iter().map(|k| k.name()).collect::<Vec<_>>().join(", "),
        })
    }
}

/// A control source handed to a consumer that has no way to evaluate it.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{study} cannot use a {control} control (it takes: {takes})")]
pub struct UnsupportedControl {
    pub study: &'static str,
    pub control: &'static str,
    pub takes: String,
}

/// The proposal `q` of the draws.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Proposal {
    /// `q ∝ lum(b)` over every term.
    Luminance,
    /// `q = 0.9 q_value + 0.1 uniform`, `q_value ∝ lum(b)` on terms without a trusted record
    /// (`q ∝ lum(b)` when none remain).
    Active,
    /// Over the unresolved terms only, `∝ lum(b) max(sqrt(g (1 - g)), SHAPING_FLOOR)` with `g`
    /// the guess (the certified family; see [`shaped_weight`]).
    Shaped,
}

/// How a receiver's rays are drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sampler {
    /// No rays: the control's sum is the output (a plug-in, biased by design).
    PlugIn,
    /// Independent draws from the proposal (C1 over the unresolved terms when certified).
    Iid,
    /// C2 sequential elimination: each draw leaves the problem once traced.
    Sequential,
}

impl MethodSpec {
    /// The certified family's support rule (`None`: a memory method).
    pub const fn support(self) -> Option<Support> {
        match self.memory {
            Memory::Facts(s) => Some(s),
            _ => None,
        }
    }
    pub fn sequential(self) -> bool {
        self.sampler == Sampler::Sequential
    }
    pub fn draws_rays(self) -> bool {
        self.sampler != Sampler::PlugIn
    }
    pub fn uses_world_memory(self) -> bool {
        matches!(self.memory, Memory::World { .. })
    }
    /// Reads the previous frame's observations (a screen-space cache).
    pub fn uses_screen_history(self) -> bool {
        self.memory == Memory::Screen
    }
    pub fn guarded(self) -> bool {
        self.memory == Memory::World { guard: true }
    }
    /// Needs the counterfactual head (and a fact store that keeps margins).
    pub fn counterfactual_control(self) -> bool {
        self.control == ControlSource::Counterfactual(())
    }
    /// A negative control, wrong by design (every old fact trusted): reported, never on a
    /// matched-time front.
    pub fn negative_control(self) -> bool {
        self.memory == Memory::Facts(Support::Unsafe)
    }
    /// Why the runner cannot render this combination, if it cannot: certified methods (facts)
    /// and only they shape their proposal over the unresolved terms and may eliminate
    /// sequentially; a counterfactual guess needs certified facts; a plug-in needs a memory.
    pub fn check(self) -> Result<(), &'static str> {
        let facts = self.support().is_some();
        if facts != (self.proposal == Proposal::Shaped) {
            return Err("the shaped proposal is the certified family's, and only theirs");
        }
        if self.sampler == Sampler::Sequential && !facts {
            return Err("sequential elimination needs stored facts");
        }
        if self.sampler == Sampler::PlugIn && (facts || self.memory == Memory::None) {
            return Err("a plug-in is a memory method's control summed, without rays");
        }
        if self.control == ControlSource::Counterfactual(())
            && !matches!(self.memory, Memory::Facts(Support::Certificates(_)))
        {
            return Err("the counterfactual head reads certificate facts' margins");
        }
        if self.control == ControlSource::Zero && facts {
            return Err("certified methods correct a guess; zero leaves nothing to certify against");
        }
        if matches!(self.control, ControlSource::Student(()) | ControlSource::Teacher(())) {
            return Err("the future heads are controls prepared ahead of a frame, not a frame method's");
        }
        Ok(())
    }
}

const fn spec(memory: Memory, control: ControlSource, proposal: Proposal, sampler: Sampler) -> MethodSpec {
    MethodSpec { memory, control, proposal, sampler }
}

/// Every method: its identity, its display and serde name, and what it is. The one place a
/// method is defined (rows in declaration order; a unit test checks the order and the names).
const TABLE: [(Method, &str, MethodSpec); 16] = {
    use ControlSource::{Constant, Zero};
    const PRIOR: ControlSource = ControlSource::Prior(());
    const COUNTERFACTUAL: ControlSource = ControlSource::Counterfactual(());
    use Proposal::{Active, Luminance, Shaped};
    use Sampler::{Iid, PlugIn, Sequential};
    const WORLD: Memory = Memory::World { guard: false };
    const CERTIFIED: Memory = Memory::Facts(Support::Certificates(Rule::GlobalLedger));
    [
        (Method::RawImportance, "raw_importance", spec(Memory::None, Zero, Luminance, Iid)),
        (Method::NeuralCv, "neural_cv", spec(Memory::None, PRIOR, Luminance, Iid)),
        (Method::ScreenCv, "screen_cv", spec(Memory::Screen, PRIOR, Luminance, Iid)),
        (Method::ConstantWorldCv, "constant_world_cv", spec(WORLD, Constant, Luminance, Iid)),
        (Method::WorldCv, "world_cv", spec(WORLD, PRIOR, Luminance, Iid)),
        (Method::ActiveWorldCv, "active_world_cv", spec(WORLD, PRIOR, Active, Iid)),
        (Method::WorldPlugIn, "world_plug_in", spec(WORLD, PRIOR, Luminance, PlugIn)),
        (Method::GuardedActive, "guarded_active", spec(Memory::World { guard: true }, PRIOR, Active, Iid)),
        (Method::GlobalReset, "global_reset", spec(Memory::Facts(Support::Reset), PRIOR, Shaped, Sequential)),
        (Method::CertificateIid, "certificate_iid", spec(CERTIFIED, PRIOR, Shaped, Iid)),
        (Method::CertificateElimination, "certificate_elimination", spec(CERTIFIED, PRIOR, Shaped, Sequential)),
        (
            Method::CertificateEliminationPerSphere,
            "certificate_elimination_per_sphere",
            spec(Memory::Facts(Support::Certificates(Rule::PerSphere)), PRIOR, Shaped, Sequential),
        ),
        (
            Method::CertificateEliminationSnapshot,
            "certificate_elimination_snapshot",
            spec(Memory::Facts(Support::Certificates(Rule::Snapshot)), PRIOR, Shaped, Sequential),
        ),
        (
            Method::ConstantPriorCertificates,
            "constant_prior_certificates",
            spec(CERTIFIED, Constant, Shaped, Sequential),
        ),
        (
            Method::UnsafeElimination,
            "unsafe_elimination",
            spec(Memory::Facts(Support::Unsafe), PRIOR, Shaped, Sequential),
        ),
        (
            Method::CertificateEliminationCf,
            "certificate_elimination_cf",
            spec(CERTIFIED, COUNTERFACTUAL, Shaped, Sequential),
        ),
    ]
};

impl Method {
    pub const E8: [Method; 7] = [
        Method::RawImportance,
        Method::NeuralCv,
        Method::ConstantWorldCv,
        Method::ScreenCv,
        Method::WorldCv,
        Method::ActiveWorldCv,
        Method::WorldPlugIn,
    ];
    pub const E9: [Method; 5] =
        [Method::RawImportance, Method::WorldCv, Method::ActiveWorldCv, Method::ScreenCv, Method::GuardedActive];

    pub const E10: [Method; 10] = [
        Method::RawImportance,
        Method::GuardedActive,
        Method::GlobalReset,
        Method::CertificateIid,
        Method::CertificateElimination,
        Method::ConstantPriorCertificates,
        Method::UnsafeElimination,
        Method::CertificateEliminationPerSphere,
        Method::CertificateEliminationSnapshot,
        Method::CertificateEliminationCf,
    ];
    /// Every method, in declaration order (the rows of the table).
    pub const ALL: [Method; TABLE.len()] = {
        let mut all = [Method::RawImportance; TABLE.len()];
        let mut k = 0;
        while k < TABLE.len() {
            all[k] = TABLE[k].0;
            k += 1;
        }
        all
    };

    /// What the method is.
    pub const fn spec(self) -> MethodSpec {
        TABLE[self as usize].2
    }
    /// Display name, also the serde name in every record.
    pub const fn name(self) -> &'static str {
        TABLE[self as usize].1
    }
    /// The method's part of every random-number seed keyed by method (the studies' bootstrap
    /// resamples). Frozen: it must never change, so that renaming a method for display cannot
    /// move a published interval. It is the display name the intervals were first drawn under:
    /// the counterfactual-control method was displayed as `certificate_elimination_cf_control`
    /// before its display name was aligned with its serde name.
    pub fn seed_key(self) -> &'static str {
        match self {
            Method::CertificateEliminationCf => "certificate_elimination_cf_control",
            m => m.name(),
        }
    }
    pub fn parse(s: &str) -> Option<Method> {
        Self::ALL.iter().copied().find(|m| m.name() == s)
    }
}

/// What a method may read when it freezes a receiver's control and proposal.
pub struct OnlineState<'a> {
    pub memory: &'a WorldMemory,
    pub screen: &'a ScreenHistory,
    /// Prior visibility of the receiver's terms, one per emitter (E8/E9: at the initial
    /// geometry; E10: at the frame's announced geometry).
    pub prior: &'a [f32],
    pub p_const: f64,
}

/// The visibility guesses `vhat_j` (control `h_j = b_j vhat_j`) of one receiver of a memory
/// method: its memory's value where it has one, else its guess. (A certified method's
/// unresolved terms take the guess; the runner builds them with the certificates.)
///
/// Written into `out` (cleared first), so a frame's tiles reuse one vector for every receiver.
#[inline(always)]
pub fn control_into(spec: MethodSpec, receiver: usize, s: &OnlineState<'_>, out: &mut Vec<f64>) {
    // Plain loops with the spec's choices taken once: written as one `extend` over a closure
    // that matched both per term, this ran out of line (an uninlined `Map::fold`) even inside
    // the AVX2 tile. The values are the same: each term's memory value where it has one, else
    // its guess.
    let n = s.prior.len();
    out.clear();
    // A method's spec never holds the future heads (MethodSpec::check).
    match spec.control {
        ControlSource::Zero => out.resize(n, 0.0),
        ControlSource::Constant => out.resize(n, s.p_const),
        ControlSource::Prior(())
        | ControlSource::Counterfactual(())
        | ControlSource::Student(())
        | ControlSource::Teacher(()) => {
            out.resize(n, 0.0);
            for (o, &p) in out.iter_mut().zip(s.prior) {
                *o = p as f64;
            }
        }
    }
    match spec.memory {
        Memory::Screen => {
            for (j, o) in out.iter_mut().enumerate() {
                if let Some(v) = s.screen.get(key(receiver, j)) {
                    *o = v as u8 as f64;
                }
            }
        }
        Memory::World { .. } => {
            // A block shorter than the scene's emitters: its missing terms were never observed.
            let block = s.memory.receiver(receiver).unwrap_or(&[]);
            for (o, r) in out.iter_mut().zip(block) {
                if let Some(r) = r {
                    *o = r.visible() as u8 as f64;
                }
            }
        }
        Memory::None | Memory::Facts(_) => {}
    }
}

/// The active proposal's first pass over one receiver: each term's luminance into `out`, zero
/// where memory holds a trusted record, and the sums of both (open, all) in term order.
///
/// Out of line for the reason given at `Certified::control_sum`: inlined into the guard's tile
/// loop, `base_sum` lived on the stack, so each term's addition waited on a store and a reload
/// of it (a profile of the guard's batch put 24% of its tile's own samples on that pair).
/// The trust test is a comparison, not a branch: which terms are trusted changes from receiver
/// to receiver.
#[inline(never)]
fn open_luminances(b: &[Rgb], block: &[Option<Record>], memory: &WorldMemory, out: &mut [f64]) -> (f64, f64) {
    let (mut open_sum, mut base_sum) = (0.0, 0.0);
    for (j, (w, &c)) in out.iter_mut().zip(b).enumerate() {
        let lum = luminance(c);
        let open = if memory.trusts(block.get(j).copied().flatten()) { 0.0 } else { lum };
        open_sum += open;
        base_sum += lum;
        *w = open;
    }
    (open_sum, base_sum)
}

/// Unnormalised proposal weights of one receiver of a memory method. Every term with `b != 0`
/// keeps positive mass. (The shaped proposal depends on the certificates of the frame: the
/// runner builds it with them, from [`shaped_weight`].)
/// Written into `out` (cleared first), as [`control_into`].
#[inline(always)]
pub fn proposal_into(spec: MethodSpec, receiver: usize, b: &[Rgb], s: &OnlineState<'_>, out: &mut Vec<f64>) {
    // Plain loops, as in [`control_into`].
    let luminances = |out: &mut Vec<f64>| {
        out.clear();
        out.resize(b.len(), 0.0);
        for (w, &c) in out.iter_mut().zip(b) {
            *w = luminance(c);
        }
    };
    match spec.proposal {
        Proposal::Active => {
            // One pass: each term's luminance goes into `out` with the trusted ones zeroed (the
            // open weights), and both sums are taken in term order. Both are only compared
            // with zero and divide only when positive, so the sign of a zero start cannot
            // matter. The scaling pass after it then needs no trust test (that test and its
            // branch there were ~2% of the guard's batch), and the rare cases that need the
            // unzeroed luminances (a dark receiver, nothing open) recompute them: the same
            // values as scaling one vector of luminances with the trusted terms zeroed when
            // any mass is open (`tests::control_and_proposal_loops_equal_their_definitions`).
            let block = s.memory.receiver(receiver).unwrap_or(&[]);
            out.clear();
            out.resize(b.len(), 0.0);
            let (open_sum, base_sum) = open_luminances(b, block, s.memory, out);
            if base_sum == 0.0 {
                luminances(out);
                return; // a dark receiver: nothing to draw (the estimator draws nothing)
            }
            let vsum = if open_sum > 0.0 {
                open_sum
            } else {
                luminances(out);
                base_sum
            };
            let terms = out.len() as f64;
            for w in out.iter_mut() {
                *w = 0.9 * *w / vsum + 0.1 / terms;
            }
        }
        Proposal::Luminance | Proposal::Shaped => luminances(out),
    }
}

#[cfg(test)]
mod tests {
    use super::Method;

    /// The seed keys the shipped study intervals were drawn with. A display rename must leave
    /// this list alone (change `name`, never `seed_key`).
    #[test]
    fn seed_keys_are_the_ones_the_shipped_intervals_used() {
        let keys: Vec<&str> = Method::ALL.iter().map(|m| m.seed_key()).collect();
        assert_eq!(
            keys,
            [
                "raw_importance",
                "neural_cv",
                "screen_cv",
                "constant_world_cv",
                "world_cv",
                "active_world_cv",
                "world_plug_in",
                "guarded_active",
                "global_reset",
                "certificate_iid",
                "certificate_elimination",
                "certificate_elimination_per_sphere",
                "certificate_elimination_snapshot",
                "constant_prior_certificates",
                "unsafe_elimination",
                "certificate_elimination_cf_control",
            ]
        );
    }

    /// The table's rows are in declaration order (so `spec` and `name` index it by
    /// discriminant) and every method is a combination the runner can render.
    #[test]
    fn the_table_is_in_declaration_order_and_every_spec_is_renderable() {
        for (k, (m, name, spec)) in super::TABLE.iter().enumerate() {
            assert_eq!(*m as usize, k, "{name}: row {k} is out of declaration order");
            assert_eq!(m.spec(), *spec);
            assert_eq!(spec.check(), Ok(()), "{name}");
        }
        let names: std::collections::BTreeSet<&str> = Method::ALL.iter().map(|m| m.name()).collect();
        assert_eq!(names.len(), Method::ALL.len(), "names are unique");
    }

    /// The checks refuse the combinations the runner has no path for.
    #[test]
    fn combinations_without_a_runner_path_are_refused() {
        use super::{ControlSource, Memory, MethodSpec, Proposal, Sampler, Support};
        use crate::certificate::Rule;
        let certified = Memory::Facts(Support::Certificates(Rule::GlobalLedger));
        let bad = [
            MethodSpec {
                memory: certified,
                control: ControlSource::Prior(()),
                proposal: Proposal::Luminance,
                sampler: Sampler::Iid,
            },
            MethodSpec {
                memory: Memory::None,
                control: ControlSource::Prior(()),
                proposal: Proposal::Shaped,
                sampler: Sampler::Iid,
            },
            MethodSpec {
                memory: Memory::World { guard: false },
                control: ControlSource::Prior(()),
                proposal: Proposal::Luminance,
                sampler: Sampler::Sequential,
            },
            MethodSpec {
                memory: Memory::None,
                control: ControlSource::Prior(()),
                proposal: Proposal::Luminance,
                sampler: Sampler::PlugIn,
            },
            MethodSpec {
                memory: Memory::Facts(Support::Reset),
                control: ControlSource::Counterfactual(()),
                proposal: Proposal::Shaped,
                sampler: Sampler::Sequential,
            },
            MethodSpec {
                memory: certified,
                control: ControlSource::Zero,
                proposal: Proposal::Shaped,
                sampler: Sampler::Sequential,
            },
        ];
        for spec in bad {
            assert!(spec.check().is_err(), "{spec:?}");
        }
    }

    /// `parse` is the inverse of `name`, and `name` is the serde name (records and tables
    /// say the same), on every method.
    #[test]
    fn every_name_parses_back_and_is_the_serde_name() {
        for m in Method::ALL {
            assert_eq!(Method::parse(m.name()), Some(m));
            assert_eq!(serde_json::to_value(m).unwrap(), m.name());
        }
    }

    /// The plain loops of `control_into` and `proposal_into` against the definitions they
    /// replaced (a closure per term; the luminances, then the trusted terms zeroed and scaled),
    /// bit for bit, for every method, on receivers with trusted, distrusted and missing
    /// records, one whose every term is trusted (nothing open) and a dark one.
    #[test]
    fn control_and_proposal_loops_equal_their_definitions() {
        use super::{ControlSource, Memory, OnlineState, Proposal, control_into, proposal_into};
        use crate::Rgb;
        use crate::memory::{ScreenHistory, WorldMemory, key};
        use datagen::scene::luminance;

        let emitters = 6;
        let mut memory = WorldMemory::sized_for(emitters);
        // Receiver 0: two records distrusted by a revocation, then one trusted; receiver 1:
        // every term trusted; receiver 2: nothing; receiver 3: dark, one trusted record.
        memory.commit_all(vec![vec![(key(0, 0), true), (key(0, 2), false)]]);
        memory.revoke();
        let mut fresh = vec![(key(0, 3), true), (key(3, 1), true)];
        fresh.extend((0..emitters).map(|j| (key(1, j), j % 2 == 0)));
        memory.commit_all(vec![fresh]);
        let mut screen = ScreenHistory::default();
        screen.record(key(0, 1), true);
        screen.record(key(2, 4), false);
        screen.end_frame();
        let prior: Vec<f32> = (0..emitters).map(|j| 0.1 + 0.13 * j as f32).collect();
        let s = OnlineState { memory: &memory, screen: &screen, prior: &prior, p_const: 0.37 };
        let lit: Vec<Rgb> = (0..emitters).map(|j| [0.3 + j as f64, 0.0, 0.7 / (1 + j) as f64]).collect();
        let mut partly_dark = lit.clone();
        partly_dark[2] = [0.0; 3];
        let rows: [(usize, Vec<Rgb>); 4] =
            [(0, partly_dark), (1, lit.clone()), (2, lit.clone()), (3, vec![[0.0; 3]; emitters])];

        let trusted = |receiver: usize, j: usize| {
            memory.receiver(receiver).and_then(|b| b.get(j).copied().flatten()).is_some_and(|r| memory.is_trusted(&r))
        };
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        let (mut control, mut proposal) = (Vec::new(), Vec::new());
        for m in Method::ALL {
            let spec = m.spec();
            for (receiver, b) in &rows {
                let receiver = *receiver;
                let expected_control: Vec<f64> = (0..emitters)
                    .map(|j| {
                        let remembered = match spec.memory {
                            Memory::Screen => screen.get(key(receiver, j)),
                            Memory::World { .. } => memory.get(key(receiver, j)).map(|r| r.visible()),
                            Memory::None | Memory::Facts(_) => None,
                        };
                        let guess = match spec.control {
                            ControlSource::Zero => 0.0,
                            ControlSource::Constant => 0.37,
                            _ => prior[j] as f64,
                        };
                        remembered.map_or(guess, |v| v as u8 as f64)
                    })
                    .collect();
                let mut expected_proposal: Vec<f64> = b.iter().map(|&c| luminance(c)).collect();
                if spec.proposal == Proposal::Active {
                    let open_sum: f64 =
                        (0..emitters).map(|j| if trusted(receiver, j) { 0.0 } else { expected_proposal[j] }).sum();
                    let base_sum: f64 = expected_proposal.iter().sum();
                    if base_sum != 0.0 {
                        let (open, vsum) = if open_sum > 0.0 { (true, open_sum) } else { (false, base_sum) };
                        for (j, w) in expected_proposal.iter_mut().enumerate() {
                            let v = if open && trusted(receiver, j) { 0.0 } else { *w };
                            *w = 0.9 * v / vsum + 0.1 / emitters as f64;
                        }
                    }
                }
                control_into(spec, receiver, &s, &mut control);
                proposal_into(spec, receiver, b, &s, &mut proposal);
                assert_eq!(bits(&control), bits(&expected_control), "{} control, receiver {receiver}", m.name());
                assert_eq!(bits(&proposal), bits(&expected_proposal), "{} proposal, receiver {receiver}", m.name());
            }
        }
        // The cases the test means to reach: something open, nothing open, a dark receiver.
        assert!(trusted(0, 3) && !trusted(0, 0) && (0..emitters).all(|j| trusted(1, j)) && trusted(3, 1));
    }
}
