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
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum AxisRule {
    /// Values must be > 0 (ω_h, physical speeds).
    Positive,
    /// Values must be >= 0 (backlash, scale factors).
    NonNegative,
    /// Any finite value (parameter axes: the parameter's own validation applies).
    Any,
}

/// `count` values from `start` to `stop` (both included), linearly or geometrically spaced.
/// The end points are exact.
#[cfg(test)]
pub(crate) fn spaced(start: f64, stop: f64, count: usize, spacing: Spacing) -> Vec<f64> {
    (0..count).map(|i| spaced_value(start, stop, count, i, spacing)).collect()
}

/// Value `i` of [`spaced`], without building the list.
fn spaced_value(start: f64, stop: f64, count: usize, i: usize, spacing: Spacing) -> f64 {
    if i == 0 {
        start
    } else if i == count - 1 {
        stop
    } else {
        let t = i as f64 / (count - 1) as f64;
        match spacing {
            Spacing::Linear => start + (stop - start) * t,
            Spacing::Log => (start.ln() + (stop.ln() - start.ln()) * t).exp(),
        }
    }
}

/// A value with where it came from, for duplicate errors: the axis key, then `[item]` when the
/// axis is a list and `[index]` when the value comes from a range. The key is only formatted for
/// an error, so that a long range costs 32 bytes a value while it is checked.
struct Sourced {
    value: f64,
    item: Option<u32>,
    index: Option<u32>,
    line: Option<usize>,
}

impl Sourced {
    fn key(&self, axis: &str) -> String {
        let mut k = axis.to_string();
        for i in [self.item, self.index].into_iter().flatten() {
            k.push_str(&format!("[{i}]"));
        }
        k
    }
}

/// Where expanded values go: bare values (8 bytes each), or [`Sourced`] ones for the error
/// message once a duplicate is known to exist.
trait Sink {
    fn reserve(&mut self, n: usize);
    fn push(&mut self, value: f64, item: Option<u32>, index: Option<u32>, line: Option<usize>);
}

impl Sink for Vec<f64> {
    fn reserve(&mut self, n: usize) {
        Vec::reserve(self, n);
    }
    fn push(&mut self, value: f64, _: Option<u32>, _: Option<u32>, _: Option<usize>) {
        Vec::push(self, value);
    }
}

impl Sink for Vec<Sourced> {
    fn reserve(&mut self, n: usize) {
        Vec::reserve(self, n);
    }
    fn push(&mut self, value: f64, item: Option<u32>, index: Option<u32>, line: Option<usize>) {
        Vec::push(self, Sourced { value, item, index, line });
    }
}

fn check_value(
    origin: &str,
    key: &str,
    line: Option<usize>,
    x: f64,
    rule: AxisRule,
) -> Result<(), PlanError> {
    let checked = match rule {
        AxisRule::Positive => crate::limits::OMEGA.check(x),
        AxisRule::NonNegative => crate::limits::BACKLASH.check(x),
        AxisRule::Any => Ok(()),
    };
    checked.map_err(|m| PlanError::invalid(origin, line, key, m))
}

/// Expands one `{ start, stop, count, spacing }` table.
fn expand_range(
    sec: &Section<'_>,
    rule: AxisRule,
    item: Option<u32>,
    out: &mut impl Sink,
) -> Result<(), PlanError> {
    sec.check_keys(&["start", "stop", "count", "spacing"])?;
    let need =
        |k: &str| sec.err(sec.line, k, "is required in a range table { start, stop, count }");
    let (start, start_line) = sec.f64("start")?.ok_or_else(|| need("start"))?;
    let (stop, stop_line) = sec.f64("stop")?.ok_or_else(|| need("stop"))?;
    let count_entry = sec.get("count").ok_or_else(|| need("count"))?;
    let count = as_int(sec.origin, &sec.key("count"), &count_entry.item, 1, MAX_COUNT)? as usize;
    let spacing = match sec.str("spacing")? {
        None => Spacing::Linear,
        Some(("linear", _)) => Spacing::Linear,
        Some(("log", _)) => Spacing::Log,
        Some((s, line)) => {
            return Err(sec.err(
                line,
                "spacing",
                format!("expected \"linear\" or \"log\", got \"{s}\""),
            ));
        }
    };
    check_value(sec.origin, &sec.key("start"), start_line, start, rule)?;
    check_value(sec.origin, &sec.key("stop"), stop_line, stop, rule)?;
    if start > stop {
        return Err(sec.err(
            start_line,
            "start",
            format!("start ({start}) must be <= stop ({stop})"),
        ));
    }
    if start == stop && count > 1 {
        return Err(sec.err(
            count_entry.item.line,
            "count",
            format!("start == stop ({start}) gives one value, but count = {count}"),
        ));
    }
    if spacing == Spacing::Log && start <= 0.0 {
        return Err(sec.err(
            start_line,
            "start",
            format!("log spacing needs start > 0, got {start}"),
        ));
    }
    out.reserve(count);
    for i in 0..count {
        out.push(
            spaced_value(start, stop, count, i, spacing),
            item,
            Some(i as u32),
            count_entry.item.line,
        );
    }
    Ok(())
}

/// Expands one axis entry; `key` names it, `at` is its index when the axis is a list.
fn expand_item(
    origin: &str,
    key: &str,
    at: Option<u32>,
    item: &Item,
    rule: AxisRule,
    out: &mut impl Sink,
) -> Result<(), PlanError> {
    match &item.value {
        Value::Table(t) => {
            expand_range(&Section { origin, path: key, table: t, line: item.line }, rule, at, out)
        }
        _ => {
            let x = as_f64(origin, key, item)?;
            check_value(origin, key, item.line, x, rule)?;
            out.push(x, at, None, item.line);
            Ok(())
        }
    }
}

/// Reads an axis: a number list, a range table, or a list of numbers and range tables.
/// The values come back sorted ascending; two values equal to 1e-12 relative are an error.
pub(crate) fn read_axis(
    origin: &str,
    key: &str,
    item: &Item,
    rule: AxisRule,
) -> Result<Vec<f64>, PlanError> {
    let mut values: Vec<f64> = Vec::new();
    expand_axis(origin, key, item, rule, &mut values)?;
    if values.len() as i64 > MAX_COUNT {
        return Err(PlanError::invalid(
            origin,
            item.line,
            key,
            format!("at most {MAX_COUNT} values, got {}", values.len()),
        ));
    }
    values.sort_by(f64::total_cmp);
    if values.windows(2).any(|w| too_close(w[0], w[1])) {
        // Expanded again with their sources, to name both in the error.
        drop(values);
        return Err(duplicate_error(origin, key, item, rule));
    }
    Ok(values)
}

/// Two grid values closer than 1e-12 relative.
fn too_close(a: f64, b: f64) -> bool {
    (b - a).abs() <= 1e-12 * a.abs().max(b.abs())
}

/// Expands a whole axis into `vals`.
fn expand_axis(
    origin: &str,
    key: &str,
    item: &Item,
    rule: AxisRule,
    vals: &mut impl Sink,
) -> Result<(), PlanError> {
    match &item.value {
        Value::Array(items) => {
            if items.is_empty() {
                return Err(PlanError::invalid(origin, item.line, key, "the list is empty"));
            }
            for (i, x) in items.iter().enumerate() {
                expand_item(origin, &format!("{key}[{i}]"), Some(i as u32), x, rule, vals)?;
            }
        }
        Value::Table(_) => expand_item(origin, key, None, item, rule, vals)?,
        other => {
            return Err(PlanError::invalid(
                origin,
                item.line,
                key,
                format!(
                    "expected a list of values or {{ start, stop, count }}, got {}",
                    other.type_name()
                ),
            ))
        }
    }
    Ok(())
}

/// The duplicate-value error of an axis known to hold two too-close values, naming both.
fn duplicate_error(origin: &str, key: &str, item: &Item, rule: AxisRule) -> PlanError {
    let mut vals: Vec<Sourced> = Vec::new();
    if let Err(e) = expand_axis(origin, key, item, rule, &mut vals) {
        return e;
    }
    vals.sort_by(|a, b| a.value.total_cmp(&b.value));
    let Some(w) = vals.windows(2).find(|w| too_close(w[0].value, w[1].value)) else {
        return PlanError::invalid(
            origin,
            item.line,
            key,
            "duplicate values: grid values must be distinct",
        );
    };
    let (a, b) = (&w[0], &w[1]);
    let (ka, kb) = (a.key(key), b.key(key));
    let at = if ka == kb { String::new() } else { format!(" (`{ka}` and `{kb}`)") };
    PlanError::invalid(
        origin,
        b.line,
        key,
        format!("duplicate value {}{at}: grid values must be distinct", b.value),
    )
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
