//! A small document tree shared by TOML and JSON input, each value carrying its 1-based line
//! (TOML only), and typed readers whose errors name the full dotted key and the line.

use std::path::Path;

use crate::error::{line_of, unknown_key_message, PlanError};
use toml::de::{DeTable, DeValue};
use toml::Spanned;

/// A parsed value.
#[derive(Debug, Clone)]
pub(crate) enum Value {
    Str(String),
    Int(i64),
    Float(f64),
    Bool(bool),
    Array(Vec<Item>),
    Table(Table),
    Null,
    Datetime,
}

impl Value {
    /// The value's type as a user would name it.
    pub(crate) fn type_name(&self) -> &'static str {
        match self {
            Value::Str(_) => "a string",
            Value::Int(_) => "an integer",
            Value::Float(_) => "a float",
            Value::Bool(_) => "a boolean",
            Value::Array(_) => "a list",
            Value::Table(_) => "a table",
            Value::Null => "null",
            Value::Datetime => "a date-time",
        }
    }
}

/// A value and the line it starts on.
#[derive(Debug, Clone)]
pub(crate) struct Item {
    pub value: Value,
    pub line: Option<usize>,
}

/// One `key = value` of a table.
#[derive(Debug, Clone)]
pub(crate) struct Entry {
    pub key: String,
    pub line: Option<usize>,
    pub item: Item,
}

/// A table, entries in source order (TOML) or key order (JSON).
#[derive(Debug, Clone, Default)]
pub(crate) struct Table {
    pub entries: Vec<Entry>,
}

impl Table {
    /// The entry for `key`.
    pub(crate) fn get(&self, key: &str) -> Option<&Entry> {
        self.entries.iter().find(|e| e.key == key)
    }
}

/// A sweep or continuation file's text, its name for errors (`origin`) and the directory a
/// relative `model.params` path is looked up in (the file's own; `.` for a bare file name).
pub(crate) fn read_file(path: &Path) -> Result<(String, String, &Path), PlanError> {
    let origin = path.display().to_string();
    let text = read_text(path, &origin)?;
    let base = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    Ok((text, origin, base))
}

/// The text of an input file; a read error names it (`origin`) and the key `file`.
pub(crate) fn read_text(path: &Path, origin: &str) -> Result<String, PlanError> {
    std::fs::read_to_string(path).map_err(|cause| PlanError::Io {
        origin: origin.to_string(),
        line: None,
        key: "file".to_string(),
        path: path.to_path_buf(),
        cause,
    })
}

/// Parses a TOML document into a [`Table`].
pub(crate) fn parse_toml(text: &str, origin: &str) -> Result<Table, PlanError> {
    let root = DeTable::parse(text).map_err(|e| {
        let line = e.span().map(|s| line_of(text, s.start));
        // Name what the error points at (e.g. the key of a "duplicate key") when it is short.
        let at = e
            .span()
            .and_then(|s| text.get(s))
            .map(str::trim)
            .filter(|s| !s.is_empty() && s.len() <= 40 && !s.contains('\n'))
            .map_or(String::new(), |s| format!(" (at `{s}`)"));
        PlanError::Syntax {
            origin: origin.to_string(),
            line,
            message: format!("invalid TOML: {}{at}", e.message()),
        }
    })?;
    convert_table(text, origin, "", root.get_ref())
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

fn convert_table(
    text: &str,
    origin: &str,
    path: &str,
    t: &DeTable<'_>,
) -> Result<Table, PlanError> {
    let mut entries: Vec<(usize, Entry)> = Vec::with_capacity(t.len());
    for (k, v) in t.iter() {
        let key: &str = k.get_ref();
        let kpath = join(path, key);
        let start = k.span().start;
        let item = convert_value(text, origin, &kpath, v)?;
        entries
            .push((start, Entry { key: key.to_string(), line: Some(line_of(text, start)), item }));
    }
    entries.sort_by_key(|(s, _)| *s);
    Ok(Table { entries: entries.into_iter().map(|(_, e)| e).collect() })
}

fn convert_value(
    text: &str,
    origin: &str,
    path: &str,
    v: &Spanned<DeValue<'_>>,
) -> Result<Item, PlanError> {
    let line = Some(line_of(text, v.span().start));
    let value = match v.get_ref() {
        DeValue::String(s) => Value::Str(s.to_string()),
        DeValue::Integer(i) => match i64::from_str_radix(i.as_str(), i.radix()) {
            Ok(n) => Value::Int(n),
            Err(_) => {
                return Err(PlanError::invalid(
                    origin,
                    line,
                    path,
                    format!("integer {i} is out of range"),
                ))
            }
        },
        DeValue::Float(f) => {
            let s = f.as_str();
            match s.parse::<f64>() {
                Ok(x) => Value::Float(x),
                Err(_) if s.contains("nan") => Value::Float(f64::NAN),
                Err(_) => {
                    return Err(PlanError::invalid(
                        origin,
                        line,
                        path,
                        format!("cannot read the number `{s}`"),
                    ))
                }
            }
        }
        DeValue::Boolean(b) => Value::Bool(*b),
        DeValue::Datetime(_) => Value::Datetime,
        DeValue::Array(a) => {
            let mut items = Vec::with_capacity(a.len());
            for (i, x) in a.iter().enumerate() {
                items.push(convert_value(text, origin, &format!("{path}[{i}]"), x)?);
            }
            Value::Array(items)
        }
        DeValue::Table(t) => Value::Table(convert_table(text, origin, path, t)?),
    };
    Ok(Item { value, line })
}

/// Parses a JSON document (an object at the top) into a [`Table`]; lines are unknown.
pub(crate) fn parse_json(text: &str, origin: &str) -> Result<Table, PlanError> {
    let v: serde_json::Value = serde_json::from_str(text).map_err(|e| PlanError::Syntax {
        origin: origin.to_string(),
        line: Some(e.line()),
        message: format!("invalid JSON: {e}"),
    })?;
    match from_json(v).value {
        Value::Table(t) => Ok(t),
        other => Err(PlanError::Syntax {
            origin: origin.to_string(),
            line: None,
            message: format!("expected a JSON object at the top, got {}", other.type_name()),
        }),
    }
}

fn from_json(v: serde_json::Value) -> Item {
    use serde_json::Value as J;
    let value = match v {
        J::Null => Value::Null,
        J::Bool(b) => Value::Bool(b),
        J::Number(n) => match n.as_i64() {
            Some(i) => Value::Int(i),
            None => Value::Float(n.as_f64().unwrap_or(f64::NAN)),
        },
        J::String(s) => Value::Str(s),
        J::Array(a) => Value::Array(a.into_iter().map(from_json).collect()),
        J::Object(m) => Value::Table(Table {
            entries: m
                .into_iter()
                .map(|(key, v)| Entry { key, line: None, item: from_json(v) })
                .collect(),
        }),
    };
    Item { value, line: None }
}

/// A table being read: its origin and dotted path, for errors.
#[derive(Clone, Copy)]
pub(crate) struct Section<'a> {
    pub origin: &'a str,
    /// Dotted path of this table (`""` at the top).
    pub path: &'a str,
    pub table: &'a Table,
    /// Line of the table's own header or key, when known.
    pub line: Option<usize>,
}

impl<'a> Section<'a> {
    /// The full dotted key path of `key` in this table.
    pub(crate) fn key(&self, key: &str) -> String {
        join(self.path, key)
    }

    /// An error about `key` of this table at `line`.
    pub(crate) fn err(
        &self,
        line: Option<usize>,
        key: &str,
        message: impl Into<String>,
    ) -> PlanError {
        PlanError::invalid(self.origin, line, self.key(key), message)
    }

    /// Fails on the first key (in source order) not in `allowed`, suggesting the closest one.
    pub(crate) fn check_keys(&self, allowed: &[&str]) -> Result<(), PlanError> {
        match self.table.entries.iter().find(|e| !allowed.contains(&e.key.as_str())) {
            Some(e) => Err(self.err(e.line, &e.key, unknown_key_message(&e.key, allowed))),
            None => Ok(()),
        }
    }

    /// The entry for `key`.
    pub(crate) fn get(&self, key: &str) -> Option<&'a Entry> {
        self.table.get(key)
    }

    /// The sub-table `key` (with its path), if present; an error if `key` is not a table.
    pub(crate) fn table(&self, key: &str, path: &'a str) -> Result<Option<Section<'a>>, PlanError> {
        let Some(e) = self.get(key) else { return Ok(None) };
        match &e.item.value {
            Value::Table(t) => {
                Ok(Some(Section { origin: self.origin, path, table: t, line: e.line }))
            }
            other => {
                Err(self.err(e.line, key, format!("expected a table, got {}", other.type_name())))
            }
        }
    }

    /// An optional string.
    pub(crate) fn str(&self, key: &str) -> Result<Option<(&'a str, Option<usize>)>, PlanError> {
        let Some(e) = self.get(key) else { return Ok(None) };
        Ok(Some((as_str(self.origin, &self.key(key), &e.item)?, e.item.line)))
    }

    /// An optional finite number.
    pub(crate) fn f64(&self, key: &str) -> Result<Option<(f64, Option<usize>)>, PlanError> {
        let Some(e) = self.get(key) else { return Ok(None) };
        Ok(Some((as_f64(self.origin, &self.key(key), &e.item)?, e.item.line)))
    }

    /// An optional integer in `min..=max`.
    pub(crate) fn int(
        &self,
        key: &str,
        min: i64,
        max: i64,
    ) -> Result<Option<(i64, Option<usize>)>, PlanError> {
        let Some(e) = self.get(key) else { return Ok(None) };
        Ok(Some((as_int(self.origin, &self.key(key), &e.item, min, max)?, e.item.line)))
    }

    /// An optional boolean.
    pub(crate) fn bool(&self, key: &str) -> Result<Option<bool>, PlanError> {
        let Some(e) = self.get(key) else { return Ok(None) };
        match e.item.value {
            Value::Bool(b) => Ok(Some(b)),
            ref other => Err(self.err(
                e.item.line,
                key,
                format!("expected true or false, got {}", other.type_name()),
            )),
        }
    }
}

/// The string in `item`.
pub(crate) fn as_str<'i>(origin: &str, key: &str, item: &'i Item) -> Result<&'i str, PlanError> {
    match &item.value {
        Value::Str(s) => Ok(s),
        other => Err(PlanError::invalid(
            origin,
            item.line,
            key,
            format!("expected a string, got {}", other.type_name()),
        )),
    }
}

/// The finite number in `item` (integers are accepted).
pub(crate) fn as_f64(origin: &str, key: &str, item: &Item) -> Result<f64, PlanError> {
    let x = match item.value {
        Value::Float(x) => x,
        Value::Int(i) => i as f64,
        ref other => {
            return Err(PlanError::invalid(
                origin,
                item.line,
                key,
                format!("expected a number, got {}", other.type_name()),
            ))
        }
    };
    if !x.is_finite() {
        return Err(PlanError::invalid(
            origin,
            item.line,
            key,
            format!("must be a finite number, got {x}"),
        ));
    }
    Ok(x)
}

/// The integer in `item`, in `min..=max`.
pub(crate) fn as_int(
    origin: &str,
    key: &str,
    item: &Item,
    min: i64,
    max: i64,
) -> Result<i64, PlanError> {
    let n = match item.value {
        Value::Int(i) => i,
        Value::Float(x) => {
            return Err(PlanError::invalid(
                origin,
                item.line,
                key,
                format!("expected an integer, got the float {x}"),
            ))
        }
        ref other => {
            return Err(PlanError::invalid(
                origin,
                item.line,
                key,
                format!("expected an integer, got {}", other.type_name()),
            ))
        }
    };
    if n < min {
        return Err(PlanError::invalid(
            origin,
            item.line,
            key,
            format!("must be >= {min}, got {n}"),
        ));
    }
    if n > max {
        return Err(PlanError::invalid(
            origin,
            item.line,
            key,
            format!("must be <= {max}, got {n}"),
        ));
    }
    Ok(n)
}

/// The list in `item`.
pub(crate) fn as_list<'i>(
    origin: &str,
    key: &str,
    item: &'i Item,
) -> Result<&'i [Item], PlanError> {
    match &item.value {
        Value::Array(a) => Ok(a),
        other => Err(PlanError::invalid(
            origin,
            item.line,
            key,
            format!("expected a list, got {}", other.type_name()),
        )),
    }
}

/// A list of finite numbers (`key[i]` named on error).
pub(crate) fn as_f64_list(origin: &str, key: &str, item: &Item) -> Result<Vec<f64>, PlanError> {
    as_list(origin, key, item)?
        .iter()
        .enumerate()
        .map(|(i, x)| as_f64(origin, &format!("{key}[{i}]"), x))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn toml_lines_and_order() {
        let t = parse_toml("b = 1\n\n[grid]\nomega = [1.0, 2]\n", "x.toml").unwrap();
        assert_eq!(t.entries[0].key, "b");
        assert_eq!(t.entries[0].line, Some(1));
        assert_eq!(t.entries[1].key, "grid");
        assert_eq!(t.entries[1].line, Some(3));
        let Value::Table(g) = &t.entries[1].item.value else { panic!() };
        assert_eq!(g.entries[0].line, Some(4));
        let Value::Array(a) = &g.entries[0].item.value else { panic!() };
        assert!(matches!(a[1].value, Value::Int(2)));
    }

    #[test]
    fn toml_nan_inf_and_radix() {
        let t = parse_toml("a = nan\nb = -inf\nc = 0x10\nd = 1_000.5\n", "x.toml").unwrap();
        assert!(matches!(t.entries[0].item.value, Value::Float(x) if x.is_nan()));
        assert!(matches!(t.entries[1].item.value, Value::Float(x) if x == f64::NEG_INFINITY));
        assert!(matches!(t.entries[2].item.value, Value::Int(16)));
        assert!(matches!(t.entries[3].item.value, Value::Float(x) if x == 1000.5));
    }

    #[test]
    fn syntax_error_has_line() {
        let e = parse_toml("a = 1\nb = = 2\n", "x.toml").unwrap_err();
        assert_eq!(e.line(), Some(2), "{e}");
        let e = parse_json("{\n\"a\": 1,\n}", "x.json").unwrap_err();
        assert!(e.to_string().starts_with("x.json:3:"), "{e}");
    }
}
