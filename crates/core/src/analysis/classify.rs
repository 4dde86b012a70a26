//! The response class from the collected [`Evidence`].
//!
//! **Rule** (thresholds in [`ClassifyConfig`]):
//! 1. the trajectory diverged → `diverged`;
//! 2. the section repeats with period `n ≤ max_period` (tolerance `rel_tol × extent`) →
//!    `period-n`, whatever else says (the repeat test is the most direct evidence; a
//!    contradicting strongly positive exponent is flagged as a disagreement);
//! 3. otherwise, with a Lyapunov exponent `λ₁` (per unit τ):
//!    - `λ₁ < converging_lle` (clearly contracting) and the section repeats at the loose
//!      tolerance `loose_period_factor × rel_tol` → `period-n` (a periodic orbit still
//!      settling: its points have not converged to `rel_tol` within the transient);
//!    - `λ₁ > strong_chaos_lle` → `chaotic`;
//!    - `chaos_lle < λ₁ ≤ strong_chaos_lle` → `chaotic` when corroborated by the 0-1 test
//!      (`K > k_chaos`) or by a broadband spectrum (`broadband_fraction > broadband_chaos`),
//!      else `quasi-periodic` (flagged as a disagreement);
//!    - `λ₁ ≤ chaos_lle` → `quasi-periodic` (if both the 0-1 test and the spectrum say chaos, it is
//!      flagged as a disagreement; the exponent wins because K and the broadband fraction are
//!      less reliable on records of a few hundred periods);
//!
//!    An exponent counts as positive only when it also exceeds `lle_z` (3) standard errors
//!    `lle_err` (block estimates); an exponent above `chaos_lle` but within its error of zero
//!    is `quasi-periodic` when the spectrum has discrete lines (not broadband) and `chaotic`
//!    when it is broadband (the positive exponent and the spectrum agree), flagged either way;
//!    a quasi-periodic verdict without discrete spectral lines is flagged. (Measured, issue 13:
//!    on the up-sweep 0.5–2.5 at 600 + 200 periods, rows with a positive exponent within 3
//!    errors and a broadband fraction 4–14 × `broadband_chaos` — ω_h = 1.2733: +0.0115 ±
//!    0.0038, 0.028; 1.82: +0.0175 ± 0.0068, 0.0083; 1.9067: +0.0050 ± 0.0033, 0.010 — were
//!    `quasi-periodic` when the 0-1 test was also required, where the same rows at 4000 + 400
//!    periods, or the other run, are `chaotic`.)
//! 4. without an exponent (`lyapunov = false`): `chaotic` when the spectrum is broadband
//!    (flagged when the 0-1 test disagrees), else `quasi-periodic`; the reason says
//!    "no exponent".
//!
//! **Undecided** ([`Classification::undecided`], [`Undecided`], issue 13): three verdicts of
//! rule 3 that a longer record would change — an exponent above `chaos_lle` within its error of
//! zero; one positive beyond its error, below `strong_chaos_lle` and uncorroborated (a steadily
//! expanding set that looks regular: a periodic orbit or torus being left); one compatible with
//! zero but not below `chaos_lle` beyond its error while the 0-1 test and the spectrum both say
//! chaos. The settle test does not accept such a window; the next windows pool their exponent
//! with it (`response.rs`, `Pool`), and an expanding one is never accepted.
//!
//! **Thresholds from measured exponents.** On the stroboscopic map of the forced system a
//! stable periodic response has `λ₁ < 0` and a quasi-periodic one `λ₁ ≈ 0`. The shared
//! reference (`tests/data/reference/regimes_default.json`, RK4 256 steps/period, 1000
//! transient periods, 300 recorded) measured per unit τ: period-1 −0.020, period-2 −0.017,
//! quasi-periodic +9.2e-5, chaotic +0.0197. `chaos_lle = 2e-3` lies a factor ~20 above the
//! quasi-periodic estimate and ~10 below the chaotic one; `strong_chaos_lle = 1e-2` is half the
//! chaotic value; `converging_lle = −2e-3` is a tenth of the periodic exponents.
//!
//! **Corroborating thresholds, measured** (λ of the face gear, default parameters, RK4 256
//! steps/period, 1000 + 256 periods; see `response` tests): 0-1 test K = −0.21 / −0.03 / 0.20 /
//! 0.70 and broadband fraction 4e-7 / 1e-6 / 1.7e-4 / 9.0e-3 for period-1 / period-2 /
//! quasi-periodic / chaotic; the chaotic Duffing oscillator (γ = 0.30–0.50) gives K ≥ 0.98 and
//! 0.01–0.29. With the real solvers (Gear, DP5, period-locked RK4 with kink stops; checked on
//! a scratch merge, not in this crate's tests) the face gear gave λ₁ = −0.0204 / −0.0171 /
//! +2.4e-4 / +0.017–0.028, K = 0.44–0.61 and broadband 8.6e-3–1.8e-2 at 2.05 (chaotic), K = 0.20
//! and broadband 1.7e-4 at 1.95. Hence `k_chaos = 0.5` and `broadband_chaos = 2e-3`; on
//! records of 256 section points K alone is not decisive for this attractor. The finite-record exponent of
//! the quasi-periodic response is +9e-4 over 256 periods (bounded tangent growth on the torus,
//! `O(1/t)`), which is why a weakly positive exponent needs corroboration.

use std::borrow::Cow;

use crate::analysis::poincare::PeriodConfig;
use crate::analysis::spectrum::SpectrumConfig;
use crate::analysis::zero_one::ZeroOneConfig;

/// Class of a response (dataset column `class`, docs/reference/datasets.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ResponseClass {
    /// Periodic with `n` forcing periods (`period-n`).
    Periodic(u32),
    /// Quasi-periodic (`quasi-periodic`).
    QuasiPeriodic,
    /// Chaotic (`chaotic`).
    Chaotic,
    /// The trajectory left the model's domain (`diverged`).
    Diverged,
}

impl ResponseClass {
    /// The dataset value: `period-N`, `quasi-periodic`, `chaotic` or `diverged`.
    pub fn as_str(&self) -> Cow<'static, str> {
        match self {
            ResponseClass::Periodic(1) => Cow::Borrowed("period-1"),
            ResponseClass::Periodic(2) => Cow::Borrowed("period-2"),
            ResponseClass::Periodic(4) => Cow::Borrowed("period-4"),
            ResponseClass::Periodic(n) => Cow::Owned(format!("period-{n}")),
            ResponseClass::QuasiPeriodic => Cow::Borrowed("quasi-periodic"),
            ResponseClass::Chaotic => Cow::Borrowed("chaotic"),
            ResponseClass::Diverged => Cow::Borrowed("diverged"),
        }
    }

    /// The dataset column `period`: `n` for `period-n`, 0 otherwise.
    pub fn period(&self) -> u32 {
        match self {
            ResponseClass::Periodic(n) => *n,
            _ => 0,
        }
    }
}

impl std::fmt::Display for ResponseClass {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.as_str())
    }
}

/// Settings of the analysis and the classifier's thresholds (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClassifyConfig {
    /// Period detection on the section.
    pub period: PeriodConfig,
    /// Loose tolerance factor for a slowly converging periodic orbit (default 30).
    pub loose_period_factor: f64,
    /// Line detection in the spectrum of the probe.
    pub spectrum: SpectrumConfig,
    /// The 0-1 test.
    pub zero_one: ZeroOneConfig,
    /// Exponent above which a non-periodic response may be chaotic (default 2e-3 per τ).
    pub chaos_lle: f64,
    /// Exponent above which it is chaotic without corroboration (default 1e-2 per τ).
    pub strong_chaos_lle: f64,
    /// Exponent below which a non-periodic section is a periodic orbit still settling
    /// (default −2e-3 per τ).
    pub converging_lle: f64,
    /// 0-1 test value above which it supports chaos (default 0.5).
    pub k_chaos: f64,
    /// Broadband spectral fraction above which the spectrum supports chaos (default 2e-3).
    pub broadband_chaos: f64,
    /// Smallest time fraction that counts a region as visited for contact (default 1e-6).
    pub contact_min_fraction: f64,
    /// Standard errors an exponent must exceed to count as positive (default 3).
    pub lle_z: f64,
}

impl Default for ClassifyConfig {
    fn default() -> Self {
        Self {
            period: PeriodConfig::default(),
            loose_period_factor: 30.0,
            spectrum: SpectrumConfig::default(),
            zero_one: ZeroOneConfig::default(),
            chaos_lle: 2e-3,
            strong_chaos_lle: 1e-2,
            converging_lle: -2e-3,
            k_chaos: 0.5,
            broadband_chaos: 2e-3,
            contact_min_fraction: 1e-6,
            lle_z: 3.0,
        }
    }
}

/// Everything the classifier looks at.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Evidence {
    /// The trajectory diverged.
    pub diverged: bool,
    /// Section period at `rel_tol` ([`detect_period`](crate::analysis::detect_period)).
    pub period: Option<u32>,
    /// Section period at the loose tolerance `loose_period_factor × rel_tol`.
    pub loose_period: Option<u32>,
    /// Number of section points analysed.
    pub points: usize,
    /// Distinct section points at `rel_tol`.
    pub distinct_points: usize,
    /// The scale the section tolerance is relative to: the extent of the whole recorded
    /// trajectory over all states ([`section_tolerance`](crate::analysis::poincare::section_tolerance)).
    pub section_scale: f64,
    /// The distance under which two section points count as equal (`rel_tol` of the scale,
    /// floored); the loose test uses `loose_period_factor` times it.
    pub section_tolerance: f64,
    /// Largest Lyapunov exponent per unit time, if computed.
    pub lle: Option<f64>,
    /// Its standard error (block estimates), if known.
    pub lle_err: Option<f64>,
    /// 0-1 test `K` of the probe's section values, if computed.
    pub zero_one_k: Option<f64>,
    /// Spectral lines above the threshold.
    pub line_count: usize,
    /// Broadband spectral fraction, if a spectrum was computed.
    pub broadband_fraction: Option<f64>,
}

/// The verdict.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Classification {
    /// The class.
    pub class: ResponseClass,
    /// Which rule decided it (for logs and diagnostics).
    pub reason: &'static str,
    /// Some evidence contradicts the verdict (see the module documentation).
    pub disagreement: bool,
    /// The evidence does not yet decide, and a longer record would (`None`: decided). The
    /// settle test keeps integrating such a window (docs/guide/settling.md).
    pub undecided: Option<Undecided>,
}

/// Why a verdict is left undecided (issue 13): what a longer record would change.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Undecided {
    /// The exponent is above `chaos_lle` but within `lle_z` errors of zero (quasi-periodic or
    /// chaotic: the pooled error decides).
    WithinError,
    /// The exponent is positive beyond its error, below `strong_chaos_lle`, while the 0-1 test
    /// and the spectrum look regular: a regular-looking set that expands steadily is not an
    /// attractor but a periodic orbit or torus being left slowly (at ω_h = 2.34 on the default
    /// sweep the chain leaves the period-1 orbit past its doubling, |μ| ≈ 1.004, for ~1600
    /// periods). Never settled: it runs on until the class changes or the cap.
    Expanding,
    /// The exponent is compatible with zero but not below `chaos_lle` beyond its error while
    /// the 0-1 test and the spectrum both say chaos.
    ChaosNotExcluded,
}

/// Classifies a response from its evidence (rule in the module documentation).
pub fn classify(ev: &Evidence, cfg: &ClassifyConfig) -> Classification {
    let verdict = |class, reason, disagreement| Classification {
        class,
        reason,
        disagreement,
        undecided: None,
    };
    let undecided = |class, reason, why| Classification {
        class,
        reason,
        disagreement: true,
        undecided: Some(why),
    };
    let k_says_chaos = ev.zero_one_k.is_some_and(|k| k > cfg.k_chaos);
    let spectrum_says_chaos = ev.broadband_fraction.is_some_and(|b| b > cfg.broadband_chaos);
    if ev.diverged {
        return verdict(ResponseClass::Diverged, "trajectory diverged", false);
    }
    if let Some(n) = ev.period {
        let contra = ev.lle.is_some_and(|l| l > cfg.strong_chaos_lle);
        let reason = if contra {
            "section repeats, overruling a strongly positive exponent"
        } else {
            "section repeats"
        };
        return verdict(ResponseClass::Periodic(n), reason, contra);
    }
    // An exponent counts as positive only beyond `lle_z` standard errors.
    let err = ev.lle_err.unwrap_or(0.0);
    let lines = ev.line_count > 0 && !spectrum_says_chaos;
    match ev.lle {
        Some(l) if l < cfg.converging_lle && ev.loose_period.is_some() => verdict(
            ResponseClass::Periodic(ev.loose_period.unwrap_or(1)),
            "contracting, section repeats at the loose tolerance",
            false,
        ),
        Some(l) if l > cfg.strong_chaos_lle && l > cfg.lle_z * err => verdict(
            ResponseClass::Chaotic,
            "exponent strongly positive beyond its error",
            !(k_says_chaos || spectrum_says_chaos),
        ),
        Some(l) if l > cfg.chaos_lle && l > cfg.lle_z * err => {
            if k_says_chaos || spectrum_says_chaos {
                verdict(
                    ResponseClass::Chaotic,
                    "positive exponent beyond its error, corroborated",
                    false,
                )
            } else {
                undecided(
                    ResponseClass::QuasiPeriodic,
                    "exponent positive beyond its error (below strong_chaos_lle) overruled: the \
                     0-1 test and the spectrum are regular",
                    Undecided::Expanding,
                )
            }
        }
        Some(l) if l > cfg.chaos_lle => {
            // Positive, but within its error of zero: quasi-periodic only with discrete lines;
            // a broadband spectrum with a positive exponent is the better-supported chaos.
            // Flagged either way.
            let chaos = spectrum_says_chaos;
            undecided(
                if chaos { ResponseClass::Chaotic } else { ResponseClass::QuasiPeriodic },
                if chaos {
                    "exponent positive but within its error of zero; broadband spectrum"
                } else {
                    "exponent positive but within its error of zero; discrete spectral lines"
                },
                Undecided::WithinError,
            )
        }
        // Compatible with zero, but not below `chaos_lle` beyond its error while both the 0-1
        // test and the spectrum say chaos: the exponent cannot tell yet.
        Some(l) if k_says_chaos && spectrum_says_chaos && l + cfg.lle_z * err > cfg.chaos_lle => {
            undecided(
                ResponseClass::QuasiPeriodic,
                "exponent compatible with zero but not below chaos_lle beyond its error; 0-1 \
                 test and spectrum say chaos",
                Undecided::ChaosNotExcluded,
            )
        }
        // Positive beyond its error, below chaos_lle, and nothing else says chaos: a set that
        // expands steadily yet looks regular.
        Some(l)
            if ev.lle_err.is_some()
                && l > cfg.lle_z * err
                && !(k_says_chaos || spectrum_says_chaos) =>
        {
            undecided(
                ResponseClass::QuasiPeriodic,
                "exponent below chaos_lle but positive beyond its error overruled: the 0-1 \
                 test and the spectrum are regular",
                Undecided::Expanding,
            )
        }
        Some(_) => verdict(
            ResponseClass::QuasiPeriodic,
            "no period, exponent compatible with zero, discrete spectral lines",
            (k_says_chaos && spectrum_says_chaos) || !lines,
        ),
        None if spectrum_says_chaos => {
            verdict(ResponseClass::Chaotic, "no exponent: broadband spectrum", !k_says_chaos)
        }
        None => verdict(
            ResponseClass::QuasiPeriodic,
            "no exponent: no period, discrete spectrum",
            k_says_chaos || !lines,
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The default up-sweep's ω_h 2.140 (600 + 200 periods): an exponent 0.0081 ± 0.0008, ten
    /// errors above zero and above `chaos_lle`, with a regular 0-1 test and discrete lines is
    /// `quasi-periodic` only as the 0-1 test's and the spectrum's verdict over the exponent's,
    /// and its reason says so; corroborated, the same exponent is chaos.
    #[test]
    fn a_class_against_a_significant_exponent_says_what_overrules_it() {
        let cfg = ClassifyConfig::default();
        let mut e = ev(None, Some(0.0081), Some(0.1), 1e-5);
        e.lle_err = Some(0.0008);
        e.line_count = 4;
        let c = classify(&e, &cfg);
        assert_eq!(c.class, ResponseClass::QuasiPeriodic);
        assert!(c.disagreement && c.undecided == Some(Undecided::Expanding));
        assert!(
            c.reason.contains("overruled") && c.reason.contains("0-1 test and the spectrum"),
            "{}",
            c.reason
        );
        (e.lle, e.lle_err) = (Some(0.0015), Some(0.0002));
        let c = classify(&e, &cfg);
        assert_eq!(c.class, ResponseClass::QuasiPeriodic);
        assert!(c.reason.contains("overruled"), "{}", c.reason);
        e.lle = Some(0.05);
        e.period = Some(1);
        assert!(classify(&e, &cfg).reason.contains("overruling"));
        e.period = None;
        e.lle = Some(0.0081);
        e.zero_one_k = Some(0.9);
        assert_eq!(classify(&e, &cfg).class, ResponseClass::Chaotic);
    }

    fn ev(period: Option<u32>, lle: Option<f64>, k: Option<f64>, bb: f64) -> Evidence {
        Evidence {
            period,
            lle,
            zero_one_k: k,
            broadband_fraction: Some(bb),
            points: 256,
            ..Default::default()
        }
    }

    fn check(e: Evidence, expected: &str) {
        let c = classify(&e, &ClassifyConfig::default());
        assert_eq!(c.class.as_str(), expected, "{e:?} → {c:?}");
    }

    #[test]
    fn classes_from_the_reference_exponents() {
        // Reference exponents (regimes_default.json): P1 −0.020, P2 −0.017, QP +9.2e-5, CH +0.0197.
        check(ev(Some(1), Some(-0.020), None, 0.0), "period-1");
        check(ev(Some(2), Some(-0.017), None, 0.0), "period-2");
        check(ev(None, Some(9.2e-5), Some(0.05), 0.001), "quasi-periodic");
        check(ev(None, Some(0.0197), Some(0.9), 0.3), "chaotic");
        check(ev(None, Some(0.0197), Some(0.1), 0.0), "chaotic"); // strong exponent alone
        check(ev(None, Some(5e-3), Some(0.9), 0.0), "chaotic"); // corroborated by K
        check(ev(None, Some(5e-3), Some(0.1), 0.2), "chaotic"); // corroborated by spectrum
        check(ev(None, Some(5e-3), Some(0.1), 1e-3), "quasi-periodic"); // uncorroborated
        check(ev(None, None, Some(0.95), 0.3), "chaotic");
        check(ev(None, None, Some(0.95), 1e-3), "quasi-periodic");
        // Issue 12 item 6: without the exponent (lyapunov = false) the face gear at 2.05
        // (K 0.44–0.61, broadband 8.6e-3–1.8e-2) is chaotic from its broadband spectrum.
        check(ev(None, None, Some(0.45), 9e-3), "chaotic");
        let c = classify(&ev(None, None, Some(0.45), 9e-3), &ClassifyConfig::default());
        assert!(c.reason.contains("no exponent"), "{c:?}");
        // An exponent above chaos_lle but within 3 standard errors of zero is not chaos alone:
        // the spectrum decides (discrete lines: quasi-periodic; broadband: chaotic), flagged.
        let within = Evidence { lle_err: Some(2e-3), ..ev(None, Some(5e-3), Some(0.1), 1e-3) };
        let c = classify(&within, &ClassifyConfig::default());
        assert_eq!(c.class.as_str(), "quasi-periodic");
        assert!(c.disagreement);
        let k_alone = Evidence { lle_err: Some(2e-3), ..ev(None, Some(5e-3), Some(0.9), 1e-3) };
        assert_eq!(classify(&k_alone, &ClassifyConfig::default()).class.as_str(), "quasi-periodic");
        // ω_h = 1.82 at 600 + 200 periods: +0.0175 ± 0.0068, K 0.34, broadband 0.0083.
        let broad =
            Evidence { lle_err: Some(0.0068), ..ev(None, Some(0.0175), Some(0.34), 0.0083) };
        let c = classify(&broad, &ClassifyConfig::default());
        assert_eq!(c.class.as_str(), "chaotic");
        assert!(c.disagreement);
        let sure = Evidence { lle_err: Some(1e-3), ..ev(None, Some(0.0197), Some(0.1), 0.0) };
        check(sure, "chaotic");
        check(Evidence { diverged: true, ..Default::default() }, "diverged");
        let slow = Evidence { loose_period: Some(3), ..ev(None, Some(-0.02), None, 0.0) };
        check(slow, "period-3");
        check(ev(Some(12), None, None, 0.0), "period-12");
    }

    /// Issue 13: the windows a longer record would decide are `undecided` (the settle test keeps
    /// integrating them); decided ones are not. Values measured on the up-sweep 0.5–2.5 at
    /// 600 + 200 periods.
    #[test]
    fn windows_a_longer_record_would_decide_are_undecided() {
        let cfg = ClassifyConfig::default();
        let undecided = |e: Evidence| classify(&e, &cfg).undecided.is_some();
        // 2.1267: +0.0113 ± 0.0041 (2.8σ), discrete lines: within its error of zero.
        assert!(undecided(Evidence {
            lle_err: Some(0.0041),
            ..ev(None, Some(0.0113), Some(0.15), 0.0013)
        }));
        // 2.34 at 1400 periods: +0.0022 ± 0.00017, K −0.07, 7 lines: steady expansion of a
        // regular-looking set (it later settles on a period-2 orbit).
        assert!(undecided(Evidence {
            lle_err: Some(1.7e-4),
            line_count: 7,
            ..ev(None, Some(0.0022), Some(-0.07), 9e-6)
        }));
        // 2.34 on the default sweep at 1452 periods: +0.00168 ± 0.000018, K −0.33, 6 lines,
        // below chaos_lle but 90 errors above zero: the chain leaving the period-1 orbit past
        // its doubling (it reaches the period-2 orbit ~500 periods later). Expanding.
        let leaving = Evidence {
            lle_err: Some(1.8e-5),
            line_count: 6,
            ..ev(None, Some(0.00168), Some(-0.33), 1e-6)
        };
        assert_eq!(classify(&leaving, &cfg).undecided, Some(Undecided::Expanding));
        // The same exponent with K saying chaos is decided (quasi-periodic, flagged or not).
        assert!(!undecided(Evidence { zero_one_k: Some(0.9), ..leaving }));
        // 1.40: −0.0003 ± 0.0042 while K 0.89 and the spectrum (0.0028) say chaos.
        assert!(undecided(Evidence {
            lle_err: Some(0.0042),
            line_count: 77,
            ..ev(None, Some(-0.0003), Some(0.89), 0.0028)
        }));
        // The same set, pooled to ±0.0005 at −0.0005: below chaos_lle beyond its error.
        assert!(!undecided(Evidence {
            lle_err: Some(5e-4),
            line_count: 77,
            ..ev(None, Some(-0.0005), Some(0.89), 0.0028)
        }));
        // Decided: strongly positive and corroborated; a torus near zero; a period.
        assert!(!undecided(Evidence {
            lle_err: Some(1e-3),
            ..ev(None, Some(0.02), Some(0.9), 0.2)
        }));
        assert!(!undecided(Evidence {
            lle_err: Some(1.3e-3),
            line_count: 25,
            ..ev(None, Some(2e-4), Some(0.0), 4e-5)
        }));
        assert!(!undecided(ev(Some(2), Some(0.0022), Some(-0.07), 0.0)));
        // Without an error bar (Floquet exponents, short windows) nothing is undecided.
        assert!(!undecided(ev(None, Some(-0.0003), Some(0.89), 0.0028)));
    }

    #[test]
    fn disagreement_is_flagged() {
        let cfg = ClassifyConfig::default();
        assert!(classify(&ev(Some(1), Some(0.05), None, 0.0), &cfg).disagreement);
        assert!(classify(&ev(None, Some(5e-3), Some(0.1), 0.0), &cfg).disagreement);
        assert!(!classify(&ev(None, Some(0.02), Some(0.9), 0.2), &cfg).disagreement);
        assert_eq!(ResponseClass::Chaotic.period(), 0);
        assert_eq!(ResponseClass::Periodic(8).period(), 8);
    }

    #[test]
    fn a_quasi_periodic_verdict_is_flagged_only_without_discrete_lines() {
        // The reference torus (exponent +9.2e-5, K 0.05, broadband 1e-3): with spectral lines
        // the verdict stands unflagged; with none, the spectrum does not back it.
        let cfg = ClassifyConfig::default();
        let with_lines = Evidence { line_count: 5, ..ev(None, Some(9.2e-5), Some(0.05), 1e-3) };
        let c = classify(&with_lines, &cfg);
        assert_eq!(c.class.as_str(), "quasi-periodic");
        assert!(!c.disagreement, "{c:?}");
        let without = Evidence { line_count: 0, ..with_lines };
        assert!(classify(&without, &cfg).disagreement);
        let no_exponent = Evidence { lle: None, ..with_lines };
        assert!(!classify(&no_exponent, &cfg).disagreement);
    }
}
