//! Tooth contact over the recorded window from the time spent in each dead-zone region
//! (docs/model.md, `g(λ)`): region `1` drive-side contact (λ > b), `0` separation (|λ| ≤ b),
//! `−1` back-side contact (λ < −b).
//!
//! Classes (Kahraman & Singh, J. Sound Vib. 146 (1991) 135, "no impact / single-sided /
//! double-sided impacts"): both contact sides visited → double-sided impacts; one contact side
//! and separation → single-sided impacts; one contact side only (permanent contact) → no
//! impact; separation only (free flight, the mesh force zero throughout) → no contact. A region
//! counts as visited when its time fraction exceeds `min_fraction` (rounding dust guard).

use crate::solver::StepObserver;
use crate::system::{Region, Vector};
use crate::systems::deadzone_region;

/// Tooth-contact class of a response.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Contact {
    /// One contact side only: permanent mesh contact.
    NoImpact,
    /// Separation only: the teeth never touch over the window (free flight).
    NoContact,
    /// Contact loss and re-contact on one flank: separation and one contact side.
    SingleSided,
    /// Contact on both flanks (back-side impacts).
    DoubleSided,
}

impl Contact {
    /// The dataset value (docs/reference/datasets.md): `no-impact`, `no-contact`, `single-sided`
    /// or `double-sided`.
    pub fn as_str(self) -> &'static str {
        match self {
            Contact::NoImpact => "no-impact",
            Contact::NoContact => "no-contact",
            Contact::SingleSided => "single-sided",
            Contact::DoubleSided => "double-sided",
        }
    }
}

impl std::fmt::Display for Contact {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Fractions of the recorded time spent in each region (they sum to 1 when time was recorded).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ContactFractions {
    /// Region −1: back-side contact, λ < −b.
    pub back: f64,
    /// Region 0: separation, |λ| ≤ b.
    pub separation: f64,
    /// Region 1: drive-side contact, λ > b.
    pub drive: f64,
}

/// The contact class from the time fractions (see the module documentation).
pub fn classify_contact(fr: &ContactFractions, min_fraction: f64) -> Contact {
    let back = fr.back > min_fraction;
    let sep = fr.separation > min_fraction;
    let drive = fr.drive > min_fraction;
    if back && drive {
        Contact::DoubleSided
    } else if sep && (back || drive) {
        Contact::SingleSided
    } else if sep {
        Contact::NoContact
    } else {
        Contact::NoImpact
    }
}

/// A [`StepObserver`] that adds each step's duration to the region it was taken in.
///
/// With a clearance `b`, the region of a step is that of the mean of λ (state `probe`) at its
/// two ends against `±b` — the region the step was in for a dead-zone solver that stops on the
/// kinks, and a meaningful contact measure for a smooth (polynomial) mesh too. Without one, the
/// region the solver reports is used (clamped to −1..=1).
#[derive(Debug, Clone, Copy)]
pub struct RegionClock {
    probe: usize,
    clearance: Option<f64>,
    last: f64,
    time: [f64; 3],
}

impl RegionClock {
    /// A clock for λ at index `probe`, half clearance `clearance`, started at λ = `lam0`.
    pub fn new(probe: usize, clearance: Option<f64>, lam0: f64) -> Self {
        Self { probe, clearance, last: lam0, time: [0.0; 3] }
    }

    /// Time spent in regions −1, 0, 1.
    pub fn times(&self) -> [f64; 3] {
        self.time
    }

    /// The fractions of the time recorded (all 0 when none was).
    pub fn fractions(&self) -> ContactFractions {
        let total: f64 = self.time.iter().sum();
        if total > 0.0 {
            ContactFractions {
                back: self.time[0] / total,
                separation: self.time[1] / total,
                drive: self.time[2] / total,
            }
        } else {
            ContactFractions::default()
        }
    }
}

impl<const K: usize> StepObserver<K> for RegionClock {
    #[inline]
    fn on_step(&mut self, t0: f64, t1: f64, x1: &Vector<K>, region: Region) {
        let lam = x1[self.probe];
        let r = match self.clearance {
            Some(b) => deadzone_region(0.5 * (self.last + lam), b),
            None => region.clamp(-1, 1),
        };
        self.last = lam;
        self.time[(r + 1) as usize] += t1 - t0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(back: f64, separation: f64, drive: f64, expected: Contact) {
        let fr = ContactFractions { back, separation, drive };
        assert_eq!(classify_contact(&fr, 1e-9), expected, "{fr:?}");
    }

    #[test]
    fn contact_from_fractions() {
        check(0.0, 0.0, 1.0, Contact::NoImpact);
        check(0.0, 1.0, 0.0, Contact::NoContact);
        check(1.0, 0.0, 0.0, Contact::NoImpact);
        check(0.0, 0.3, 0.7, Contact::SingleSided);
        check(0.2, 0.8, 0.0, Contact::SingleSided);
        check(0.1, 0.3, 0.6, Contact::DoubleSided);
        check(1e-12, 0.3, 0.7, Contact::SingleSided);
        check(0.0, 1e-12, 1.0, Contact::NoImpact);
        assert_eq!(Contact::DoubleSided.as_str(), "double-sided");
        assert_eq!(Contact::SingleSided.to_string(), "single-sided");
        assert_eq!(Contact::NoImpact.as_str(), "no-impact");
        assert_eq!(Contact::NoContact.as_str(), "no-contact");
        check(0.0, 0.0, 0.0, Contact::NoImpact);
    }

    #[test]
    fn clock_weights_steps_by_their_region() {
        let mut c = RegionClock::new(0, Some(1.0), 2.0);
        let x = |l: f64| Vector::<2>::new(l, 0.0);
        StepObserver::<2>::on_step(&mut c, 0.0, 1.0, &x(1.0), 1); // 2 → 1 (onto b): drive
        StepObserver::<2>::on_step(&mut c, 1.0, 1.5, &x(0.0), 0); // 1 → 0: separation
        StepObserver::<2>::on_step(&mut c, 1.5, 2.0, &x(-1.0), 0); // 0 → −1: separation
        StepObserver::<2>::on_step(&mut c, 2.0, 4.0, &x(-3.0), -1); // back
        assert_eq!(c.times(), [2.0, 1.0, 1.0]);
        let f = c.fractions();
        assert_eq!((f.back, f.separation, f.drive), (0.5, 0.25, 0.25));
        let mut r = RegionClock::new(0, None, 0.0);
        StepObserver::<2>::on_step(&mut r, 0.0, 1.0, &x(5.0), 1);
        assert_eq!(r.fractions().drive, 1.0);
    }
}
