//! The paper's numbers (`../shared/seed/…`), as printed, keyed by the headline metric they
//! compare with. This is the one place they are typed in; the report, `summary.json`, the
//! generated blocks of docs/RESULTS.md and the witness studies' tables (`cmd/witness.rs`) read
//! them from here, never from a study's output.

/// One printed number: its text in display units (a percentage as printed, e.g. "59.36" for
/// 59.36%), its printed 95% interval if any, and where the paper prints it.
pub struct PaperNumber {
    /// `family.metric`: the headline key with the study directory replaced by its family
    /// (`e8-paper-prior.x` compares with `e8.x`).
    pub key: &'static str,
    pub point: &'static str,
    pub ci: Option<(&'static str, &'static str)>,
    pub section: &'static str,
}

const fn n(key: &'static str, point: &'static str, section: &'static str) -> PaperNumber {
    PaperNumber { key, point, ci: None, section }
}

const fn ci(
    key: &'static str,
    point: &'static str,
    lo: &'static str,
    hi: &'static str,
    section: &'static str,
) -> PaperNumber {
    PaperNumber { key, point, ci: Some((lo, hi)), section }
}

pub const PAPER: &[PaperNumber] = &[
    // E1/E2 (§29.1-29.2, table of witnesses).
    ci("e1.screen.first_return_mse", "0.017245", "0.017178", "0.017311", "§29.2"),
    ci("e1.world.first_return_mse", "0.012319", "0.012189", "0.012450", "§29.2"),
    n("e1.world.all_return_mse", "0.007532", "§29.2"),
    n("e1.screen.all_return_mse", "0.011104", "§29.2"),
    ci("e2.world.first_return_mse", "0.066758", "0.066314", "0.067201", "§29.2"),
    n("e1.world_vs_screen.first_return", "28.56", "§29.2"),
    n("e1.world_vs_screen.all_return", "32.16", "§29.2"),
    n("e2.stale_world_over_screen.first_return", "3.87", "§29.2"),
    ci("e2.versioned.first_return_mse", "0.017248", "0.017181", "0.017314", "§29.2"),
    // E3 (§29.2): closed forms, then the paper's own Monte Carlo draws.
    n("e3.uniform_loss", "3.415583", "§29.2"),
    n("e3.uncertainty_only_loss", "3.415583", "§29.2"),
    n("e3.future_loss_greedy_loss", "1.584705", "§29.2"),
    n("e3.reduction_vs_uniform", "53.60", "§29.2"),
    ci("e3.monte_carlo_greedy_loss", "1.560422", "1.516022", "1.604822", "§29.2"),
    // E4/E6 print outcomes of models they do not print (RESULTS: "ours are declared").
    n("e4.optimal_predicted_distortion", "1.243035", "§29.2"),
    n("e4.optimal_measured_distortion", "1.241154", "§29.2"),
    n("e6.independence_understatement", "11.24", "§29.2"),
    n("e6.correct_joint_predicted_risk", "0.929067", "§29.2"),
    n("e6.correct_joint_measured_risk", "0.934814", "§29.2"),
    n("e6.independence_predicted_risk", "0.900000", "§29.2"),
    n("e6.independence_measured_risk", "1.001176", "§29.2"),
    // E5 (§29.2): exact.
    n("e5.task_variance_nuisance_known", "0.09091", "§29.2"),
    n("e5.task_variance_nuisance_deleted", "0.52381", "§29.2"),
    n("e5.one_ray_counted_twenty_times", "0.004975", "§29.2"),
    n("e5.value_of_h2_alone", "0", "§29.2"),
    n("e5.value_of_h2_after_h1", "0.36350", "§29.2"),
    n("e5.future_bit_teacher_mse", "0", "§29.2"),
    n("e5.future_bit_causal_mse", "1", "§29.2"),
    // E7 (§29.4).
    n("e7.constant_test_brier", "0.231951", "§29.4"),
    n("e7.paper_prior_test_brier", "0.183449", "§29.4"),
    n("e7.paper_prior_selected_epoch", "3", "§29.4"),
    // E8 (§29.5, comparison table).
    ci("e8.world_cv_vs_screen_cv.revisit", "59.36", "52.74", "63.06", "§29.5"),
    ci("e8.world_cv_vs_raw_importance.revisit", "67.08", "59.17", "72.62", "§29.5"),
    ci("e8.active_world_cv_vs_world_cv.hidden_change", "-79.11", "-86.20", "-70.75", "§29.5"),
    ci("e8.world_cv_vs_screen_cv.hidden_change", "-33.12", "-39.91", "-24.66", "§29.5"),
    ci("e8.world_cv_vs_constant_world_cv.revisit", "8.46", "-10.12", "27.65", "§29.5"),
    // E9 (§29.6).
    ci("e9.guarded_active_vs_active_world_cv.hidden_change", "46.61", "43.98", "50.89", "§29.6"),
    ci("e9.guarded_active_vs_world_cv.hidden_change", "7.12", "2.67", "12.28", "§29.6"),
    ci("e9.guarded_active_vs_raw_importance.hidden_change", "59.39", "40.55", "77.24", "§29.6"),
    ci("e9.guarded_active_vs_screen_cv.hidden_change", "-8.53", "-23.24", "6.53", "§29.6"),
    // E10 (§29.7).
    ci("e10.certificate_elimination_vs_global_reset.smooth", "98.40", "98.12", "98.75", "§29.7"),
    ci("e10.certificate_elimination_vs_guarded_active.smooth", "96.08", "95.28", "96.98", "§29.7"),
    ci("e10.certificate_elimination_vs_certificate_iid.smooth", "24.44", "23.05", "26.26", "§29.7"),
    ci("e10.certificate_elimination_vs_constant_prior_certificates.smooth", "8.02", "4.39", "13.11", "§29.7"),
    ci("e10.certificate_elimination_vs_global_reset.jump", "-0.15", "-0.43", "0.08", "§29.7"),
    n("e10.guarded_active.smooth_mse", "0.0016802", "§29.7"),
    n("e10.guarded_active.smooth_queries_per_receiver", "2.000", "§29.7"),
    n("e10.guarded_active.jump_mse", "0.0091605", "§29.7"),
    n("e10.global_reset.smooth_mse", "0.0041199", "§29.7"),
    n("e10.global_reset.smooth_queries_per_receiver", "2.000", "§29.7"),
    n("e10.global_reset.jump_mse", "0.0022135", "§29.7"),
    n("e10.certificate_iid.smooth_mse", "0.0000872", "§29.7"),
    n("e10.certificate_iid.smooth_queries_per_receiver", "1.395", "§29.7"),
    n("e10.certificate_iid.jump_mse", "0.0023075", "§29.7"),
    n("e10.certificate_elimination.smooth_mse", "0.0000659", "§29.7"),
    n("e10.certificate_elimination.smooth_queries_per_receiver", "1.203", "§29.7"),
    n("e10.certificate_elimination.jump_mse", "0.0022170", "§29.7"),
    n("e10.constant_prior_certificates.smooth_mse", "0.0000716", "§29.7"),
    n("e10.constant_prior_certificates.smooth_queries_per_receiver", "1.203", "§29.7"),
    n("e10.constant_prior_certificates.jump_mse", "0.0030531", "§29.7"),
    n("e10.unsafe_elimination.jump_mse", "0.0067465", "§29.7"),
    n("e10.certificate_elimination.false_accepts", "0", "§29.7"),
    n("e10.unsafe_elimination.false_accepts_jump", "1133574", "§29.7"),
    // E11 (§29.8).
    n("e11.global_ledger.init_queries", "147456", "§29.8"),
    n("e11.global_ledger.residual_queries", "535303", "§29.8"),
    n("e11.global_ledger.savings_including_init", "76.85", "§29.8"),
    n("e11.global_ledger.savings_after_init", "81.85", "§29.8"),
    n("e11.global_ledger.false_accepts", "0", "§29.8"),
    n("e11.fresh_shared_queries", "2949120", "§29.8"),
];

/// The paper's number for `family.metric`, if it prints one.
pub fn lookup(key: &str) -> Option<&'static PaperNumber> {
    PAPER.iter().find(|p| p.key == key)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_are_unique_and_numbers_parse() {
        for (i, p) in PAPER.iter().enumerate() {
            assert!(PAPER[..i].iter().all(|q| q.key != p.key), "duplicate key {}", p.key);
            p.point.parse::<f64>().unwrap_or_else(|_| panic!("{}: {:?}", p.key, p.point));
            if let Some((lo, hi)) = p.ci {
                let (lo, hi): (f64, f64) = (lo.parse().unwrap(), hi.parse().unwrap());
                assert!(lo <= p.point.parse::<f64>().unwrap() && p.point.parse::<f64>().unwrap() <= hi, "{}", p.key);
            }
        }
    }

    /// Every number typed here is in the paper's text, as printed.
    #[test]
    fn every_number_is_in_the_paper() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/seed/000_f4e09807088987b0.txt");
        let Ok(text) = std::fs::read_to_string(path) else {
            eprintln!("skipped: {path} is not beside this checkout");
            return;
        };
        // Counts are printed with thousands separators (1133574 as 1,133,574).
        let with_commas = |s: &str| s.parse::<i64>().map_or_else(|_| s.to_string(), crate::report::thousands);
        for p in PAPER {
            // Single digits ("0", "1", "3") are everywhere; the rest must be found verbatim.
            // A regression printed in words ("the observed 0.15% regression") is typed negative.
            if p.point.len() > 1 {
                let printed = text.contains(&with_commas(p.point))
                    || p.point.strip_prefix('-').is_some_and(|abs| text.contains(&format!("{abs}% regression")));
                assert!(printed, "{} = {} is not in the paper", p.key, p.point);
            }
            if let Some((lo, hi)) = p.ci {
                assert!(text.contains(lo) && text.contains(hi), "{}: interval not in the paper", p.key);
            }
        }
    }
}
