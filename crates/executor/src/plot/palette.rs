//! The fixed palettes shared by every figure: docs/reference/datasets.md `class` and `contact`
//! values.

/// An RGB colour.
pub type Rgb = [u8; 3];

/// Orange-to-brown shades for period-3, period-4, period-5, period-6 and longer periods.
const LONG_PERIODS: [Rgb; 5] =
    [[255, 160, 64], [255, 127, 14], [214, 100, 20], [166, 86, 40], [120, 70, 45]];

/// Colour of a solution class: period-1 blue, period-2 green, period-N (N ≥ 3) orange to brown,
/// quasi-periodic purple, chaotic red, diverged black; anything else grey.
pub fn class_colour(class: &str) -> [u8; 3] {
    match class {
        "period-1" => [31, 119, 180],
        "period-2" => [44, 160, 44],
        "quasi-periodic" => [148, 103, 189],
        "chaotic" => [214, 39, 40],
        "diverged" => [0, 0, 0],
        _ => match period_of(class) {
            Some(n) if n >= 3 => LONG_PERIODS[(n as usize - 3).min(LONG_PERIODS.len() - 1)],
            _ => [127, 127, 127],
        },
    }
}

/// N of a `period-N` class.
fn period_of(class: &str) -> Option<u32> {
    class.strip_prefix("period-")?.parse().ok()
}

/// Sort key for legends: periodic classes by N, then quasi-periodic, chaotic, diverged, others.
pub fn class_order(class: &str) -> (u32, u32, String) {
    match class {
        "quasi-periodic" => (1, 0, String::new()),
        "chaotic" => (2, 0, String::new()),
        "diverged" => (3, 0, String::new()),
        _ => match period_of(class) {
            Some(n) => (0, n, String::new()),
            None => (4, 0, class.to_string()),
        },
    }
}

/// The distinct classes of `classes`, in legend order.
pub fn classes_present<'a>(classes: impl IntoIterator<Item = &'a str>) -> Vec<String> {
    let mut v: Vec<String> = Vec::new();
    for c in classes {
        if !v.iter().any(|x| x == c) {
            v.push(c.to_string());
        }
    }
    v.sort_by_key(|c| class_order(c));
    v
}

/// Legend rows for the classes present: (label, colour) in legend order, with the periods that
/// share the last orange-brown shade merged into one row ("period ≥ 7").
pub fn legend_classes<'a>(classes: impl IntoIterator<Item = &'a str>) -> Vec<(String, Rgb)> {
    let long = LONG_PERIODS.len() as u32 + 2;
    let mut rows: Vec<(String, Rgb)> = Vec::new();
    for c in classes_present(classes) {
        match period_of(&c) {
            Some(n) if n >= long => {
                let label = format!("period ≥ {long}");
                if !rows.iter().any(|r| r.0 == label) {
                    rows.push((label, class_colour(&c)));
                }
            }
            _ => {
                let col = class_colour(&c);
                rows.push((c, col));
            }
        }
    }
    rows
}

/// The contact regimes in legend order with their colours (docs/reference/datasets.md `contact`).
const CONTACTS: [(&str, Rgb); 4] = [
    ("no-contact", [255, 255, 191]),
    ("no-impact", [166, 206, 227]),
    ("single-sided", [253, 174, 97]),
    ("double-sided", [215, 48, 39]),
];

/// Colour of a contact regime: no-contact pale yellow, no-impact light blue, single-sided
/// orange, double-sided red;
/// anything else (`unclassified`, failed rows) grey.
pub fn contact_colour(contact: &str) -> Rgb {
    CONTACTS.iter().find(|c| c.0 == contact).map_or([127, 127, 127], |c| c.1)
}

/// Legend rows for the contact regimes present, in the order no-contact, no-impact,
/// single-sided, double-sided, then others alphabetically.
pub fn legend_contacts<'a>(values: impl IntoIterator<Item = &'a str>) -> Vec<(String, Rgb)> {
    let mut v: Vec<&str> = values.into_iter().collect();
    v.sort_by_key(|c| (CONTACTS.iter().position(|k| k.0 == *c).unwrap_or(CONTACTS.len()), *c));
    v.dedup();
    v.into_iter().map(|c| (c.to_string(), contact_colour(c))).collect()
}

/// Colours of the number of coexisting attractors (`1 attractor`, `2 attractors`, …): light
/// grey for one, then stronger colours for more (five and more share the last).
const ATTRACTOR_COUNTS: [Rgb; 5] =
    [[225, 225, 225], [70, 130, 200], [240, 150, 40], [205, 40, 40], [120, 40, 150]];

/// The label of a count of coexisting attractors, as the maps show it.
pub fn attractor_count_label(n: u32) -> String {
    if n == 1 {
        "1 attractor".into()
    } else {
        format!("{n} attractors")
    }
}

fn attractor_count_of(label: &str) -> Option<u32> {
    label.split(' ').next()?.parse().ok()
}

/// The colour of an [`attractor_count_label`].
pub fn attractor_count_colour(label: &str) -> Rgb {
    match attractor_count_of(label) {
        Some(n) if n >= 1 => ATTRACTOR_COUNTS[(n as usize - 1).min(ATTRACTOR_COUNTS.len() - 1)],
        _ => [127, 127, 127],
    }
}

/// Legend rows for the attractor counts present, in increasing count.
pub fn legend_attractor_counts<'a>(
    values: impl IntoIterator<Item = &'a str>,
) -> Vec<(String, Rgb)> {
    let mut v: Vec<&str> = values.into_iter().collect();
    v.sort_by_key(|c| (attractor_count_of(c).unwrap_or(u32::MAX), *c));
    v.dedup();
    v.into_iter().map(|c| (c.to_string(), attractor_count_colour(c))).collect()
}

/// The categories of a stability chart's cells, in legend order, with their labels.
const STABILITY_CATEGORIES: [(&str, &str, Rgb); 5] = [
    ("stable", "stable (rho <= 1)", [222, 235, 247]),
    ("flip", "flip: mu < -1", [239, 101, 72]),
    ("fold", "fold: mu > 1", [65, 171, 93]),
    ("torus", "torus: complex |mu| > 1", [158, 154, 200]),
    ("failed", "no multipliers", [150, 150, 150]),
];

/// Colour of a stability chart's cell category (`stable`, `flip`, `fold`, `torus`, `failed`).
pub fn stability_colour(category: &str) -> Rgb {
    STABILITY_CATEGORIES.iter().find(|c| c.0 == category).map_or([127, 127, 127], |c| c.2)
}

/// Legend rows for the stability categories present, in legend order.
pub fn legend_stability<'a>(categories: impl IntoIterator<Item = &'a str>) -> Vec<(String, Rgb)> {
    let present: Vec<&str> = categories.into_iter().collect();
    STABILITY_CATEGORIES
        .iter()
        .filter(|c| present.contains(&c.0))
        .map(|c| (c.1.to_string(), c.2))
        .collect()
}

/// The colour of a bifurcation type's marks on regime maps (black-edged dots over the class
/// colours).
pub fn mark_colour(kind: &str) -> [u8; 3] {
    match kind {
        "period-doubling" => [0, 0, 0],
        "fold" => [255, 255, 255],
        "neimark-sacker" => [255, 221, 0],
        "grazing" => [0, 210, 210],
        "chaos-onset" => [230, 0, 230],
        "chaos-end" => [255, 160, 200],
        "jump" => [130, 130, 130],
        _ => [70, 70, 70],
    }
}

/// The short figure label of a bifurcation type (`PD`, `F`, `NS`, …; `?` for an unknown name).
pub fn short_type(kind: &str) -> &'static str {
    facegear_core::analysis::bifurcation::Kind::ALL
        .iter()
        .find(|k| k.as_str() == kind)
        .map_or("?", |k| k.short())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn attractor_counts_are_ordered_and_coloured_by_count() {
        let labels: Vec<String> = [3, 1, 2, 7].map(attractor_count_label).to_vec();
        let legend = legend_attractor_counts(labels.iter().map(String::as_str));
        let names: Vec<&str> = legend.iter().map(|(l, _)| l.as_str()).collect();
        assert_eq!(names, ["1 attractor", "2 attractors", "3 attractors", "7 attractors"]);
        assert_ne!(legend[0].1, legend[1].1);
        assert_eq!(attractor_count_colour("7 attractors"), attractor_count_colour("5 attractors"));
        assert_eq!(attractor_count_colour("unknown"), [127, 127, 127]);
    }

    #[test]
    fn palette_is_fixed_and_distinct() {
        let names = [
            "period-1",
            "period-2",
            "period-3",
            "period-4",
            "period-8",
            "quasi-periodic",
            "chaotic",
            "diverged",
        ];
        let cols: Vec<Rgb> = names.iter().map(|n| class_colour(n)).collect();
        for i in 0..cols.len() {
            for j in 0..i {
                assert_ne!(cols[i], cols[j], "{} vs {}", names[i], names[j]);
            }
        }
        assert_eq!(class_colour("diverged"), [0, 0, 0]);
        assert_eq!(class_colour("period-12"), class_colour("period-40"));
        assert_eq!(class_colour("nonsense"), [127, 127, 127]);
        assert_eq!(class_colour("period-x"), [127, 127, 127]);
        assert_ne!(contact_colour("no-impact"), contact_colour("double-sided"));
        let rows = legend_contacts(["double-sided", "no-impact", "double-sided", "unclassified"]);
        let labels: Vec<&str> = rows.iter().map(|r| r.0.as_str()).collect();
        assert_eq!(labels, ["no-impact", "double-sided", "unclassified"]);
        let contacts = ["no-contact", "no-impact", "single-sided", "double-sided"];
        for (i, a) in contacts.iter().enumerate() {
            assert_ne!(contact_colour(a), [127, 127, 127], "{a} has its own colour");
            for b in &contacts[..i] {
                assert_ne!(contact_colour(a), contact_colour(b), "{a} vs {b}");
            }
        }
        let rows = legend_contacts(["no-impact", "no-contact"]);
        assert_eq!(rows[0].0, "no-contact");
    }

    #[test]
    fn legend_order() {
        let got = classes_present([
            "chaotic",
            "period-2",
            "period-10",
            "period-1",
            "chaotic",
            "diverged",
            "quasi-periodic",
        ]);
        assert_eq!(
            got,
            ["period-1", "period-2", "period-10", "quasi-periodic", "chaotic", "diverged"]
        );
        let rows = legend_classes(["period-9", "period-3", "period-12", "chaotic", "period-7"]);
        let labels: Vec<&str> = rows.iter().map(|r| r.0.as_str()).collect();
        assert_eq!(labels, ["period-3", "period ≥ 7", "chaotic"]);
        assert_eq!(rows[1].1, class_colour("period-12"));
    }
}
