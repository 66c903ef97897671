//! Estimators over certified support (§19.9 C1, C2, C5).
//!
//! Terms with a valid certificate are exact: their contribution is added as is and they leave
//! the sampling problem. The proposal is restricted to the unresolved complement and
//! renormalised (C1). Sequential elimination (C2) makes each queried term exact and removes it
//! from the support before the next draw; once the number of unresolved terms is at most the
//! budget, every one is traced and the output is the exact sum. That branch is decided by the
//! support size, never by observed values.

use std::borrow::Cow;

use crate::Rgb;
use crate::estimator::PhysicalQueries;

/// A receiver's terms split into exact (certified) ones and the unresolved rest, with the
/// frozen control and base proposal weights of the unresolved ones. Every field may borrow: a
/// frame's batch keeps all its receivers' problems in per-tile buffers until the audit, and
/// building four vectors per receiver was a fifth of the certified batch.
#[derive(Clone, Debug)]
pub struct Certified<'a> {
    /// Unoccluded contributions of all terms (borrowed from a frame's table where one exists:
    /// a large frame keeps every receiver's problem until its audit, and `b` is most of it).
    pub b: Cow<'a, [Rgb]>,
    /// `Some(v)` for certified terms.
    pub known: Cow<'a, [Option<bool>]>,
    /// Control guesses `vhat` for unresolved terms (ignored for certified ones).
    pub vhat: Cow<'a, [f64]>,
    /// Proposal weights (positive on every unresolved, contributing term).
    pub weights: Cow<'a, [f64]>,
}

/// How a certified receiver spends its budget.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Draws {
    /// C1: iid draws from the restricted, renormalised proposal.
    Iid,
    /// C2: sequential elimination (each traced term leaves the support before the next draw).
    Sequential,
}

/// The outcome of one receiver's batch.
#[derive(Clone, Debug, PartialEq)]
pub struct Eliminated {
    pub estimate: Rgb,
    /// Terms traced, in order, with their visibility (to commit as new facts).
    pub traced: Vec<(usize, bool)>,
    /// True when every unresolved term was traced (exact output).
    pub exact: bool,
}

/// Can a term with unoccluded contribution `b` contribute at all? An uncertified term that
/// can is in the support of the draws ([`Certified::unresolved`]).
#[inline(always)]
pub fn contributes(b: Rgb) -> bool {
    // One expression of all three channels, not a short-circuiting `any`: the same verdict
    // (NaN counts as nonzero either way) without a branch per channel.
    (b[0] != 0.0) | (b[1] != 0.0) | (b[2] != 0.0)
}

/// The terms that are uncertified (`known`) and can contribute (`lit`, one per term), in order,
/// into `open` (cleared first): the support of the draws, [`Certified::unresolved`].
#[inline(always)]
pub fn unresolved_terms(known: &[Option<bool>], lit: impl Iterator<Item = bool>, open: &mut Vec<usize>) {
    // Branch-free compaction: every index is written, and the end advances past the
    // unresolved ones only (a filtered `extend` pushed one by one).
    open.clear();
    open.resize(known.len(), 0);
    let mut end = 0;
    for (j, (&k, lit)) in known.iter().zip(lit).enumerate() {
        open[end] = j;
        end += (k.is_none() & lit) as usize;
    }
    open.truncate(end);
}

fn add(a: &mut Rgb, b: Rgb, w: f64) {
    (0..3).for_each(|c| a[c] += w * b[c]);
}

impl Certified<'_> {
    /// Unresolved terms that can contribute: the support of every draw.
    pub fn unresolved(&self) -> Vec<usize> {
        let mut open = Vec::new();
        self.unresolved_into(&mut open);
        open
    }

    /// [`Certified::unresolved`] into a reused buffer (cleared first).
    fn unresolved_into(&self, open: &mut Vec<usize>) {
        unresolved_terms(&self.known, self.b.iter().map(|&b| contributes(b)), open);
    }

    /// C5: deterministic enclosure of the true radiance from the certified facts alone.
    pub fn enclosure(&self) -> (Rgb, Rgb) {
        let (mut lo, mut hi) = ([0.0; 3], [0.0; 3]);
        for j in 0..self.b.len() {
            match self.known[j] {
                Some(v) => {
                    add(&mut lo, self.b[j], v as u8 as f64);
                    add(&mut hi, self.b[j], v as u8 as f64);
                }
                None => add(&mut hi, self.b[j], 1.0),
            }
        }
        (lo, hi)
    }

    /// `Σ_j b_j x_j` with `x_j` the certified value where known, `vhat_j` elsewhere.
    ///
    /// Out of line, as [`Certified::pick`] and [`Certified::exact_over`] are: inlined into a
    /// frame's tile loop (one large function), their running sums were kept on the stack, so
    /// every term's addition waited on a store and a reload of the sum; a profile of the
    /// certified batch put a fifth of its time in this loop (docs/trials/2026-12-22-spilled-sums/).
    #[inline(never)]
    fn control_sum(&self, known: &[Option<bool>]) -> Rgb {
        let mut y = [0.0; 3];
        for ((b, k), &vhat) in self.b.iter().zip(known).zip(self.vhat.iter()) {
            // `vhat` or the certified value, read from a table by index, not chosen by a
            // branch per term: which terms are certified changes from receiver to receiver,
            // so the branch was often mispredicted (the table made the certified batch ~12%
            // faster against the guard's: docs/trials/2026-12-22-spilled-sums/).
            let entry = match *k {
                Some(v) => v as usize,
                None => 2,
            };
            add(&mut y, *b, [0.0, 1.0, vhat][entry]);
        }
        y
    }

    /// The term `u` selects under the proposal restricted to `open` (inverse CDF), and its mass.
    #[inline(never)]
    fn pick(&self, open: &[usize], u: f64) -> (usize, f64) {
        let total: f64 = open.iter().map(|&j| self.weights[j]).sum();
        // Compare unnormalised partial sums with u * total: one multiply instead of a
        // division per term.
        let target = u * total;
        let mut acc = 0.0;
        for &j in open {
            acc += self.weights[j];
            if target < acc {
                return (j, self.weights[j] / total);
            }
        }
        let j = *open.last().expect("open is non-empty");
        (j, self.weights[j] / total)
    }

    /// C1 with `n` iid draws from the proposal restricted to the unresolved terms and
    /// renormalised. A term drawn twice is queried once (C4: duplicate queries are excluded;
    /// the second draw reuses the exact answer, which does not change the estimator).
    pub fn iid(&self, us: &[f64], oracle: &mut impl PhysicalQueries) -> Eliminated {
        self.draw(Draws::Iid, us, oracle)
    }

    /// C2 with `n` draws from uniforms `us` (one per draw, common random numbers).
    pub fn sequential(&self, us: &[f64], oracle: &mut impl PhysicalQueries) -> Eliminated {
        self.draw(Draws::Sequential, us, oracle)
    }

    /// The receiver's batch, one uniform per draw.
    pub fn draw(&self, draws: Draws, us: &[f64], oracle: &mut impl PhysicalQueries) -> Eliminated {
        let mut traced = Vec::with_capacity(us.len());
        let mut open = self.unresolved();
        let (estimate, exact) = self.draw_over(draws, us, oracle, &mut open, &mut traced);
        Eliminated { estimate, traced, exact }
    }

    /// [`Certified::draw`] with the caller's buffers (a frame's batch reuses them for every
    /// receiver instead of allocating per receiver): `open` must hold [`Certified::unresolved`]
    /// (the batch finds those terms in the pass that builds the proposal weights, instead of
    /// reading every term's `known` and `b` once more) and is used up; the traced terms are
    /// appended to `traced`. Returns the estimate and whether it is exact.
    #[inline(always)]
    pub fn draw_over(
        &self,
        draws: Draws,
        us: &[f64],
        oracle: &mut impl PhysicalQueries,
        open: &mut Vec<usize>,
        traced: &mut Vec<(usize, bool)>,
    ) -> (Rgb, bool) {
        debug_assert_eq!(*open, self.unresolved(), "open is the unresolved set, in order");
        match draws {
            Draws::Iid => self.iid_over(open, us, oracle, traced),
            Draws::Sequential => self.sequential_over(open, us, oracle, traced),
        }
    }

    /// C1 over the unresolved terms `open`.
    #[inline(always)]
    fn iid_over(
        &self,
        open: &[usize],
        us: &[f64],
        oracle: &mut impl PhysicalQueries,
        traced: &mut Vec<(usize, bool)>,
    ) -> (Rgb, bool) {
        let mut estimate = self.control_sum(&self.known);
        if open.is_empty() {
            return (estimate, true);
        }
        let start = traced.len();
        let n = us.len() as f64;
        for &u in us {
            let (j, q) = self.pick(open, u);
            let v = match traced[start..].iter().find(|t| t.0 == j) {
                Some(&(_, v)) => v,
                None => {
                    let v = oracle.query(j);
                    traced.push((j, v));
                    v
                }
            };
            add(&mut estimate, self.b[j], (v as u8 as f64 - self.vhat[j]) / (q * n));
        }
        (estimate, false)
    }

    /// C2 over the unresolved terms `open` (each traced term leaves it).
    #[inline(always)]
    fn sequential_over(
        &self,
        open: &mut Vec<usize>,
        us: &[f64],
        oracle: &mut impl PhysicalQueries,
        traced: &mut Vec<(usize, bool)>,
    ) -> (Rgb, bool) {
        let n = us.len();
        if open.len() <= n {
            // Support size alone decides: trace everything left, output the exact sum.
            return (self.exact_over(open, oracle, traced), true);
        }
        // Control sum: exact where known, b * vhat elsewhere; each traced term then swaps its
        // vhat for its exact value (the same sum as recomputing it, in O(1)).
        let mut control = self.control_sum(&self.known);
        let mut estimate = [0.0; 3];
        for &u in us {
            let (pick, q) = self.pick(open, u);
            let v = oracle.query(pick);
            let mut y = control;
            add(&mut y, self.b[pick], (v as u8 as f64 - self.vhat[pick]) / q);
            add(&mut estimate, y, 1.0 / n as f64);
            add(&mut control, self.b[pick], v as u8 as f64 - self.vhat[pick]);
            traced.push((pick, v));
            open.retain(|&j| j != pick);
        }
        (estimate, false)
    }

    /// The exact sum, tracing every unresolved term of `open`. Out of line for the reason
    /// given at [`Certified::control_sum`].
    #[inline(never)]
    fn exact_over(&self, open: &[usize], oracle: &mut impl PhysicalQueries, traced: &mut Vec<(usize, bool)>) -> Rgb {
        let mut estimate = [0.0; 3];
        for j in 0..self.b.len() {
            let v = match self.known[j] {
                Some(v) => v,
                None if open.contains(&j) => {
                    let v = oracle.query(j);
                    traced.push((j, v));
                    v
                }
                None => false, // b == 0: contributes exactly nothing
            };
            add(&mut estimate, self.b[j], v as u8 as f64);
        }
        estimate
    }

    /// Residual `r_j = b_j (v_j - vhat_j)` of one channel under the true visibility.
    fn residual(&self, truth: &[bool], j: usize, ch: usize) -> f64 {
        self.b[j][ch] * (truth[j] as u8 as f64 - self.vhat[j])
    }

    /// One-draw variance over `set` (proposal restricted and renormalised), centred form
    /// `Σ q_j (r_j / q_j - R)²`.
    fn one_draw(&self, truth: &[bool], set: &[usize], ch: usize) -> f64 {
        self.one_draw_over(set.iter().copied(), truth, ch)
    }

    /// [`Certified::one_draw`] over the terms an iterator yields (walked three times), so a set
    /// with one term left out is read in place rather than collected: the same operations in
    /// the same order, so the same bits (a collected set per left-out term was most of an
    /// elimination render's audit: allocation, measured with `perf`).
    fn one_draw_over(&self, set: impl Iterator<Item = usize> + Clone, truth: &[bool], ch: usize) -> f64 {
        let total: f64 = set.clone().map(|j| self.weights[j]).sum();
        let rs: f64 = set.clone().map(|j| self.residual(truth, j, ch)).sum();
        set.map(|j| {
            let q = self.weights[j] / total;
            q * (self.residual(truth, j, ch) / q - rs).powi(2)
        })
        .sum()
    }
}

impl Certified<'_> {
    /// `E V2`: the one-draw variance of the second C2 draw, averaged over the first draw's term
    /// `j ~ q` (`Σ_j q_j V(open minus j)`), per channel. Up to [`ENUMERATED_SECOND_DRAW`] open
    /// terms it is enumerated in centred form (every floor36 record is computed so: at most 36
    /// terms), above it the linear-time form ([`Certified::second_draw_linear`]).
    fn second_draw_channels(&self, truth: &[bool], open: &[usize]) -> [f64; 3] {
        if open.len() <= ENUMERATED_SECOND_DRAW {
            self.second_draw_enumerated_channels(truth, open)
        } else {
            [0, 1, 2].map(|ch| self.second_draw_linear(truth, open, ch))
        }
    }

    /// [`Certified::second_draw_enumerated`] of the three channels in one walk: the weights'
    /// sums and `q` do not depend on the channel and each residual is computed once, while
    /// each channel's sums are the same operations in the same order, so the same bits (the
    /// enumeration was half of the E10 study's time: `perf`). Sums start where `Iterator::sum`
    /// does.
    fn second_draw_enumerated_channels(&self, truth: &[bool], open: &[usize]) -> [f64; 3] {
        let zero: f64 = std::iter::empty::<f64>().sum();
        let total: f64 = open.iter().map(|&k| self.weights[k]).sum();
        let r: Vec<[f64; 3]> = open.iter().map(|&k| [0, 1, 2].map(|ch| self.residual(truth, k, ch))).collect();
        let mut out = [zero; 3];
        for (a, &j) in open.iter().enumerate() {
            // The one-draw variance over `open` minus `j` (position `a`).
            let rest = || open.iter().zip(&r).enumerate().filter(move |&(b, _)| b != a).map(|(_, x)| x);
            let t: f64 = rest().map(|(&k, _)| self.weights[k]).sum();
            let mut rs = [zero; 3];
            for (_, rk) in rest() {
                (0..3).for_each(|ch| rs[ch] += rk[ch]);
            }
            let mut v = [zero; 3];
            for (&k, rk) in rest() {
                let q = self.weights[k] / t;
                (0..3).for_each(|ch| v[ch] += q * (rk[ch] / q - rs[ch]).powi(2));
            }
            (0..3).for_each(|ch| out[ch] += self.weights[j] / total * v[ch]);
        }
        out
    }

    fn second_draw_enumerated(&self, truth: &[bool], open: &[usize], ch: usize) -> f64 {
        let total: f64 = open.iter().map(|&k| self.weights[k]).sum();
        open.iter()
            .map(|&j| {
                let rest = open.iter().copied().filter(move |&k| k != j);
                self.weights[j] / total * self.one_draw_over(rest, truth, ch)
            })
            .sum()
    }

    /// The same quantity in O(n) instead of O(n²): with `W = Σ w`, `R = Σ r` and `S = Σ r²/w`
    /// over the open set, `V(open minus j) = (W - w_j)(S - r_j²/w_j) - (R - r_j)²` (the
    /// uncentred form of the same sum, algebraically identical; clamped at 0 against
    /// cancellation), so a 1,000-emitter scene is audited in linear time.
    fn second_draw_linear(&self, truth: &[bool], open: &[usize], ch: usize) -> f64 {
        let total: f64 = open.iter().map(|&k| self.weights[k]).sum();
        let (mut r_sum, mut s_sum) = (0.0, 0.0);
        for &k in open {
            let r = self.residual(truth, k, ch);
            r_sum += r;
            s_sum += r * r / self.weights[k];
        }
        open.iter()
            .map(|&j| {
                let (w, r) = (self.weights[j], self.residual(truth, j, ch));
                let v = (total - w) * (s_sum - r * r / w) - (r_sum - r).powi(2);
                w / total * v.max(0.0)
            })
            .sum()
    }
}

/// Open sets up to this size get the enumerated (centred) second-draw risk; larger ones the
/// linear-time form.
pub const ENUMERATED_SECOND_DRAW: usize = 64;

/// Both forms of the second-draw risk of `c`'s unresolved terms, (enumerated, linear): the
/// test that they agree is what licenses the linear form above [`ENUMERATED_SECOND_DRAW`].
pub fn second_draw_forms(c: &Certified<'_>, truth: &[bool], ch: usize) -> (f64, f64) {
    let open = c.unresolved();
    (c.second_draw_enumerated(truth, &open, ch), c.second_draw_linear(truth, &open, ch))
}

/// How a recorded risk was obtained.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RiskKind {
    /// Exact conditional expected MSE given the frozen problem (R2, or C2 with n <= 2).
    Exact,
    /// C2 with n > 2: `(1/n²) Σ_i V(S_i)` on the realised elimination path, an unbiased
    /// (Rao-Blackwellised) estimate of the exact risk; enumerating every ordered n-tuple of
    /// up to 36 terms is out of reach.
    Path,
}

/// Expected MSE (mean over channels) of an estimator over certified support, given the exact
/// visibilities `truth` (offline). Wrong certificates (the unsafe control) add their squared
/// bias: the sampled part is unbiased for the unresolved sum, so MSE = bias² + variance.
/// `traced` is the realised elimination order (used only for [`RiskKind::Path`]).
pub fn risk(
    c: &Certified<'_>,
    truth: &[bool],
    n: usize,
    sequential: bool,
    traced: &[(usize, bool)],
) -> (f64, RiskKind) {
    let open = c.unresolved();
    let mut kind = RiskKind::Exact;
    let mut out = 0.0;
    let mut second: Option<[f64; 3]> = None;
    for ch in 0..3 {
        let bias: f64 = (0..c.b.len())
            .filter_map(|j| c.known[j].map(|v| c.b[j][ch] * (v as u8 as f64 - truth[j] as u8 as f64)))
            .sum();
        let var = if open.is_empty() || (sequential && open.len() <= n) || n == 0 {
            0.0
        } else if !sequential || n == 1 {
            c.one_draw(truth, &open, ch) / n as f64
        } else if n == 2 {
            (c.one_draw(truth, &open, ch) + second.get_or_insert_with(|| c.second_draw_channels(truth, &open))[ch])
                / 4.0
        } else {
            kind = RiskKind::Path;
            let mut set = open.clone();
            let mut v = 0.0;
            for &(j, _) in traced.iter().take(n) {
                v += c.one_draw(truth, &set, ch);
                set.retain(|&k| k != j);
            }
            v / (n * n) as f64
        };
        out += bias * bias + var;
    }
    (out / 3.0, kind)
}

/// Exact expected MSE (mean over channels) of [`Certified::sequential`] with two draws, given
/// the exact visibilities `truth`: `(V1 + E V2) / 4`, with `V1` the one-draw risk over the
/// unresolved terms and `E V2` the expected risk of the second draw after the first term became
/// exact, both in centred form (the C2 two-sample audit, enumerated over the first draw).
/// Certificates are taken as correct (no bias term).
pub fn two_draw_risk(c: &Certified<'_>, truth: &[bool]) -> f64 {
    let fixed =
        Certified { known: c.known.iter().enumerate().map(|(j, k)| k.map(|_| truth[j])).collect(), ..c.clone() };
    risk(&fixed, truth, 2, true, &[]).0
}

#[cfg(test)]
mod tests {
    use super::*;
    use datagen::rng::{SceneRng, Stream};

    /// The three-channel walk gives each channel's enumerated second-draw risk bit for bit:
    /// open sets of 3 to 40 terms, random and exact controls (zero residuals, where a sum's
    /// starting zero decides the sign of the result), contributions with zero channels.
    #[test]
    fn the_three_channel_second_draw_is_each_channels_bit_for_bit() {
        let mut rng = SceneRng::new("tests/elimination/channels", Stream::Labels);
        for trial in 0..400 {
            let n = 3 + rng.below(38) as usize;
            let truth: Vec<bool> = (0..n).map(|_| rng.uniform() < 0.6).collect();
            let b: Vec<Rgb> = (0..n)
                .map(|_| {
                    let mut x = [rng.range(0.0, 2.0), rng.range(0.0, 1e-3), rng.range(0.0, 5.0)];
                    if trial % 5 == 0 {
                        x[1] = 0.0;
                    }
                    x
                })
                .collect();
            let vhat: Vec<f64> =
                (0..n).map(|j| if trial % 7 == 0 { truth[j] as u8 as f64 } else { rng.uniform() }).collect();
            let known: Vec<Option<bool>> = (0..n).map(|j| (rng.uniform() < 0.2).then_some(truth[j])).collect();
            let weights: Vec<f64> = (0..n).map(|_| rng.range(1e-3, 1.0)).collect();
            let c = Certified { b: b.into(), known: known.into(), vhat: vhat.into(), weights: weights.into() };
            let open = c.unresolved();
            let together = c.second_draw_enumerated_channels(&truth, &open);
            for (ch, t) in together.iter().enumerate() {
                assert_eq!(
                    t.to_bits(),
                    c.second_draw_enumerated(&truth, &open, ch).to_bits(),
                    "trial {trial}, channel {ch}, {} open",
                    open.len()
                );
            }
        }
    }
}
