//! Grid axes: a list of values, a `{ start, stop, count, spacing }` range, or a list mixing
//! both (ranges concatenated), expanded to sorted, distinct values.

use crate::document::{as_f64, as_int, Item, Section, Value};
use crate::error::PlanError;

/// Largest `count` of one range.
pub(crate) const MAX_COUNT: i64 = 10_000_000;

/// How the values of a range are spaced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Spacing {
    Linear,
    Log,
}

/// What the axis may hold.
#[derive(Debug, Clone, Copy)]
pub(crate) struct AxisRule {
    /// `true`: values must be > 0 (ω_h); `false`: values must be >= 0 (backlash).
    pub positive: bool,
}

/// `count` values from `start` to `stop` (both included), linearly or geometrically spaced.
/// The end points are exact.
pub(crate) fn spaced(start: f64, stop: f64, count: usize, spacing: Spacing) -> Vec<f64> {
    if count == 1 {
        return vec![start];
    }
    let n = (count - 1) as f64;
    (0..count)
        .map(|i| {
            if i == 0 {
                start
            } else if i == count - 1 {
                stop
            } else {
                let t = i as f64 / n;
                match spacing {
                    Spacing::Linear => start + (stop - start) * t,
                    Spacing::Log => (start.ln() + (stop.ln() - start.ln()) * t).exp(),
                }
            }
        })
        .collect()
}

/// A value with where it came from, for duplicate errors.
struct Sourced {
    value: f64,
    key: String,
    line: Option<usize>,
}

fn check_value(origin: &str, key: &str, line: Option<usize>, x: f64, rule: AxisRule) -> Result<(), PlanError> {
    if rule.positive && x <= 0.0 {
        return Err(PlanError::invalid(origin, line, key, format!("must be > 0, got {x}")));
    }
    if !rule.positive && x < 0.0 {
        return Err(PlanError::invalid(origin, line, key, format!("must be >= 0, got {x}")));
    }
    Ok(())
}

/// Expands one `{ start, stop, count, spacing }` table.
fn expand_range(sec: &Section<'_>, rule: AxisRule, out: &mut Vec<Sourced>) -> Result<(), PlanError> {
    sec.check_keys(&["start", "stop", "count", "spacing"])?;
    let need = |k: &str| sec.err(sec.line, k, "is required in a range table { start, stop, count }");
    let (start, start_line) = sec.f64("start")?.ok_or_else(|| need("start"))?;
    let (stop, stop_line) = sec.f64("stop")?.ok_or_else(|| need("stop"))?;
    let count_entry = sec.get("count").ok_or_else(|| need("count"))?;
    let count = as_int(sec.origin, &sec.key("count"), &count_entry.item, 1, MAX_COUNT)? as usize;
    let spacing = match sec.str("spacing")? {
        None => Spacing::Linear,
        Some(("linear", _)) => Spacing::Linear,
        Some(("log", _)) => Spacing::Log,
        Some((s, line)) => {
            return Err(sec.err(line, "spacing", format!("expected \"linear\" or \"log\", got \"{s}\"")));
        }
    };
    check_value(sec.origin, &sec.key("start"), start_line, start, rule)?;
    check_value(sec.origin, &sec.key("stop"), stop_line, stop, rule)?;
    if start > stop {
        return Err(sec.err(start_line, "start", format!("start ({start}) must be <= stop ({stop})")));
    }
    if start == stop && count > 1 {
        return Err(sec.err(
            count_entry.item.line,
            "count",
            format!("start == stop ({start}) gives one value, but count = {count}"),
        ));
    }
    if spacing == Spacing::Log && start <= 0.0 {
        return Err(sec.err(start_line, "start", format!("log spacing needs start > 0, got {start}")));
    }
    for (i, v) in spaced(start, stop, count, spacing).into_iter().enumerate() {
        out.push(Sourced { value: v, key: format!("{}[{i}]", sec.path), line: count_entry.item.line });
    }
    Ok(())
}

fn expand_item(origin: &str, key: &str, item: &Item, rule: AxisRule, out: &mut Vec<Sourced>) -> Result<(), PlanError> {
    match &item.value {
        Value::Table(t) => expand_range(&Section { origin, path: key, table: t, line: item.line }, rule, out),
        _ => {
            let x = as_f64(origin, key, item)?;
            check_value(origin, key, item.line, x, rule)?;
            out.push(Sourced { value: x, key: key.to_string(), line: item.line });
            Ok(())
        }
    }
}

/// Reads an axis: a number list, a range table, or a list of numbers and range tables.
/// The values come back sorted ascending; two values equal to 1e-12 relative are an error.
pub(crate) fn read_axis(origin: &str, key: &str, item: &Item, rule: AxisRule) -> Result<Vec<f64>, PlanError> {
    let mut vals = Vec::new();
    match &item.value {
        Value::Array(items) => {
            if items.is_empty() {
                return Err(PlanError::invalid(origin, item.line, key, "the list is empty"));
            }
            for (i, x) in items.iter().enumerate() {
                expand_item(origin, &format!("{key}[{i}]"), x, rule, &mut vals)?;
            }
        }
        Value::Table(_) => expand_item(origin, key, item, rule, &mut vals)?,
        other => {
            return Err(PlanError::invalid(
                origin,
                item.line,
                key,
                format!("expected a list of values or {{ start, stop, count }}, got {}", other.type_name()),
            ))
        }
    }
    if vals.len() as i64 > MAX_COUNT {
        return Err(PlanError::invalid(origin, item.line, key, format!("at most {MAX_COUNT} values, got {}", vals.len())));
    }
    vals.sort_by(|a, b| a.value.total_cmp(&b.value));
    for w in vals.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        if (b.value - a.value).abs() <= 1e-12 * a.value.abs().max(b.value.abs()) {
            let at = if a.key == b.key { String::new() } else { format!(" (`{}` and `{}`)", a.key, b.key) };
            return Err(PlanError::invalid(
                origin,
                b.line,
                key,
                format!("duplicate value {}{at}: grid values must be distinct", b.value),
            ));
        }
    }
    Ok(vals.into_iter().map(|s| s.value).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn linear_ends_exact() {
        let v = spaced(0.5, 2.5, 401, Spacing::Linear);
        assert_eq!(v.len(), 401);
        assert_eq!(v[0], 0.5);
        assert_eq!(v[400], 2.5);
        assert!((v[200] - 1.5).abs() < 1e-15);
    }

    #[test]
    fn log_is_geometric() {
        let v = spaced(0.1, 10.0, 5, Spacing::Log);
        assert_eq!(v[0], 0.1);
        assert_eq!(v[4], 10.0);
        for w in v.windows(2) {
            assert!((w[1] / w[0] - 10f64.sqrt()).abs() < 1e-12, "{v:?}");
        }
    }

    #[test]
    fn single_value() {
        assert_eq!(spaced(1.0, 2.0, 1, Spacing::Linear), vec![1.0]);
    }
}
