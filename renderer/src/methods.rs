//! The E8/E9/E10 methods (PROTOCOL §4): which control and which proposal each one freezes,
//! from the state it is allowed to see. None of them sees the exact reference.
//!
//! Two families: *memory* methods (E8/E9 and E10's v2 guard) keep every term in the sampling
//! problem and use stored values only as fallible controls; *certified* methods (E10) delete
//! terms whose stored fact is exact by a validity rule and sample only the unresolved rest.

use datagen::scene::luminance;

use crate::Rgb;
use crate::certificate::Rule;
use crate::memory::{ScreenHistory, WorldMemory, key};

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
    /// Every method, in declaration order.
    pub const ALL: [Method; 16] = [
        Method::RawImportance,
        Method::NeuralCv,
        Method::ScreenCv,
        Method::ConstantWorldCv,
        Method::WorldCv,
        Method::ActiveWorldCv,
        Method::WorldPlugIn,
        Method::GuardedActive,
        Method::GlobalReset,
        Method::CertificateIid,
        Method::CertificateElimination,
        Method::CertificateEliminationPerSphere,
        Method::CertificateEliminationSnapshot,
        Method::ConstantPriorCertificates,
        Method::UnsafeElimination,
        Method::CertificateEliminationCf,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Method::RawImportance => "raw_importance",
            Method::NeuralCv => "neural_cv",
            Method::ScreenCv => "screen_cv",
            Method::ConstantWorldCv => "constant_world_cv",
            Method::WorldCv => "world_cv",
            Method::ActiveWorldCv => "active_world_cv",
            Method::WorldPlugIn => "world_plug_in",
            Method::GuardedActive => "guarded_active",
            Method::GlobalReset => "global_reset",
            Method::CertificateIid => "certificate_iid",
            Method::CertificateElimination => "certificate_elimination",
            Method::CertificateEliminationPerSphere => "certificate_elimination_per_sphere",
            Method::CertificateEliminationSnapshot => "certificate_elimination_snapshot",
            Method::ConstantPriorCertificates => "constant_prior_certificates",
            Method::UnsafeElimination => "unsafe_elimination",
            Method::CertificateEliminationCf => "certificate_elimination_cf",
        }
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
    /// The certified family: which facts count as exact (None for memory methods).
    pub fn support(self) -> Option<Support> {
        Some(match self {
            Method::GlobalReset => Support::Reset,
            Method::CertificateIid
            | Method::CertificateElimination
            | Method::ConstantPriorCertificates
            | Method::CertificateEliminationCf => Support::Certificates(Rule::GlobalLedger),
            Method::CertificateEliminationPerSphere => Support::Certificates(Rule::PerSphere),
            Method::CertificateEliminationSnapshot => Support::Certificates(Rule::Snapshot),
            Method::UnsafeElimination => Support::Unsafe,
            _ => return None,
        })
    }
    /// C2 sequential elimination (certified methods other than certificate iid).
    pub fn sequential(self) -> bool {
        self.support().is_some() && self != Method::CertificateIid
    }
    /// Control and proposal from p_const instead of the neural prior.
    pub fn constant_prior(self) -> bool {
        self == Method::ConstantPriorCertificates
    }
    pub fn uses_world_memory(self) -> bool {
        matches!(
            self,
            Method::ConstantWorldCv
                | Method::WorldCv
                | Method::ActiveWorldCv
                | Method::WorldPlugIn
                | Method::GuardedActive
        )
    }
    pub fn draws_rays(self) -> bool {
        self != Method::WorldPlugIn
    }
    pub fn guarded(self) -> bool {
        self == Method::GuardedActive
    }
    /// An unresolved term with an expired fact takes its control from the counterfactual head,
    /// so the method's fact store keeps each fact's margin and geometry.
    pub fn counterfactual_control(self) -> bool {
        self == Method::CertificateEliminationCf
    }
    /// A negative control, wrong by design: reported, but never on a matched-time front.
    pub fn negative_control(self) -> bool {
        self == Method::UnsafeElimination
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

/// The visibility guesses `vhat_j` (control `h_j = b_j vhat_j`) of one receiver.
pub fn control(m: Method, receiver: usize, s: &OnlineState<'_>) -> Vec<f64> {
    let block = s.memory.receiver(receiver);
    let control = |j: usize| {
        let k = key(receiver, j);
        let stored = block.and_then(|b| b.get(j).copied().flatten()).map(|r| r.visible as u8 as f64);
        let prior = s.prior[j] as f64;
        match m {
            Method::RawImportance => 0.0,
            Method::NeuralCv => prior,
            Method::ScreenCv => s.screen.get(k).map_or(prior, |v| v as u8 as f64),
            Method::ConstantWorldCv => stored.unwrap_or(s.p_const),
            Method::WorldCv | Method::ActiveWorldCv | Method::WorldPlugIn | Method::GuardedActive => {
                stored.unwrap_or(prior)
            }
            // Certified methods: the control of an *unresolved* term (certified terms are exact).
            Method::ConstantPriorCertificates => s.p_const,
            Method::GlobalReset
            | Method::CertificateIid
            | Method::CertificateElimination
            | Method::CertificateEliminationPerSphere
            | Method::CertificateEliminationSnapshot
            | Method::CertificateEliminationCf
            | Method::UnsafeElimination => prior,
        }
    };
    (0..s.prior.len()).map(control).collect()
}

/// Unnormalised proposal weights of one receiver. Every term with `b != 0` keeps positive mass.
pub fn proposal(m: Method, receiver: usize, b: &[Rgb], s: &OnlineState<'_>) -> Vec<f64> {
    let base: Vec<f64> = b.iter().map(|&c| luminance(c)).collect();
    match m {
        Method::ActiveWorldCv | Method::GuardedActive => {
            let block = s.memory.receiver(receiver);
            let trusted =
                |j: usize| block.and_then(|b| b.get(j).copied().flatten()).is_some_and(|r| s.memory.is_trusted(&r));
            let open: Vec<f64> = (0..base.len()).map(|j| if trusted(j) { 0.0 } else { base[j] }).collect();
            let open_sum: f64 = open.iter().sum();
            let base_sum: f64 = base.iter().sum();
            if base_sum == 0.0 {
                return base; // a dark receiver: nothing to draw (the estimator draws nothing)
            }
            let (value, vsum) = if open_sum > 0.0 { (&open, open_sum) } else { (&base, base_sum) };
            let terms = base.len() as f64;
            value.iter().map(|&v| 0.9 * v / vsum + 0.1 / terms).collect()
        }
        _ => base,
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

    /// `parse` is the inverse of `name`, and `name` is the serde name (records and tables
    /// say the same), on every method.
    #[test]
    fn every_name_parses_back_and_is_the_serde_name() {
        for m in Method::ALL {
            assert_eq!(Method::parse(m.name()), Some(m));
            assert_eq!(serde_json::to_value(m).unwrap(), m.name());
        }
    }
}
