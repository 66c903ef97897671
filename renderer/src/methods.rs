//! The E8/E9 methods (PROTOCOL §4): which control and which proposal each one freezes, from
//! the state it is allowed to see. None of them sees the exact reference.

use datagen::scene::{EMITTERS, luminance};

use crate::Rgb;
use crate::memory::{ScreenHistory, WorldMemory, key};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize)]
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
    /// trust epoch before the next batch.
    GuardedActive,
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
        }
    }
    pub fn parse(s: &str) -> Option<Method> {
        Self::E8.iter().chain(&[Method::GuardedActive]).copied().find(|m| m.name() == s)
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
}

/// What a method may read when it freezes a receiver's control and proposal.
pub struct OnlineState<'a> {
    pub memory: &'a WorldMemory,
    pub screen: &'a ScreenHistory,
    /// Prior visibility of the receiver's 36 terms (from the initial geometry).
    pub prior: &'a [f32],
    pub p_const: f64,
}

/// The visibility guesses `vhat_j` (control `h_j = b_j vhat_j`) of one receiver.
pub fn control(m: Method, receiver: usize, s: &OnlineState<'_>) -> [f64; EMITTERS] {
    std::array::from_fn(|j| {
        let k = key(receiver, j);
        let stored = s.memory.get(k).map(|r| r.visible as u8 as f64);
        let prior = s.prior[j] as f64;
        match m {
            Method::RawImportance => 0.0,
            Method::NeuralCv => prior,
            Method::ScreenCv => s.screen.get(k).map_or(prior, |v| v as u8 as f64),
            Method::ConstantWorldCv => stored.unwrap_or(s.p_const),
            Method::WorldCv | Method::ActiveWorldCv | Method::WorldPlugIn | Method::GuardedActive => {
                stored.unwrap_or(prior)
            }
        }
    })
}

/// Unnormalised proposal weights of one receiver. Every term with `b != 0` keeps positive mass.
pub fn proposal(m: Method, receiver: usize, b: &[Rgb], s: &OnlineState<'_>) -> [f64; EMITTERS] {
    let base: [f64; EMITTERS] = std::array::from_fn(|j| luminance(b[j]));
    match m {
        Method::ActiveWorldCv | Method::GuardedActive => {
            let open: [f64; EMITTERS] =
                std::array::from_fn(|j| if s.memory.trusted(key(receiver, j)).is_some() { 0.0 } else { base[j] });
            let open_sum: f64 = open.iter().sum();
            let base_sum: f64 = base.iter().sum();
            let (value, vsum) = if open_sum > 0.0 { (open, open_sum) } else { (base, base_sum) };
            std::array::from_fn(|j| 0.9 * value[j] / vsum + 0.1 / EMITTERS as f64)
        }
        _ => base,
    }
}
