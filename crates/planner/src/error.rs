//! [`PlanError`]: every way a sweep file, a parameter file or a shard argument can be wrong, each
//! naming where (origin and line) and what (the key).

use std::fmt;
use std::path::PathBuf;

/// An error that stops planning: bad input (exit code 2 in the CLI) or an unreadable file.
///
/// Every variant carries the origin (a file path, or `command line`), the 1-based line when
/// the input has one (TOML always; JSON only for syntax errors), and, where a key is to blame,
/// its full dotted path (`grid.omega.count`, `model.eps[2]`, `physical.Ak[1]`, `--shard`).
/// `Display` reads `origin:line: key: message`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PlanError {
    /// A value, a key or a combination of keys is invalid.
    #[error("{}: {key}: {message}", Location(origin, *line))]
    Invalid {
        /// File path (or `command line`).
        origin: String,
        /// 1-based line, when known.
        line: Option<usize>,
        /// Full dotted key path, e.g. `grid.omega.count`.
        key: String,
        /// What is wrong and what is expected.
        message: String,
    },
    /// The text is not valid TOML or JSON.
    #[error("{}: {message}", Location(origin, *line))]
    Syntax {
        /// File path.
        origin: String,
        /// 1-based line of the offending text, when known.
        line: Option<usize>,
        /// The parser's description.
        message: String,
    },
    /// A file could not be read.
    #[error("{}: {key}: cannot read `{}`: {cause}", Location(origin, *line), path.display())]
    Io {
        /// The file that names the unreadable file (or the unreadable file itself).
        origin: String,
        /// Line of the naming key, when known.
        line: Option<usize>,
        /// The key that names the file (`model.params`), or `file`.
        key: String,
        /// The unreadable path.
        path: PathBuf,
        /// The underlying error. Shown in the message and deliberately not a `source()`, so that
        /// a report that prints the chain (`{:#}`) does not say it twice.
        cause: std::io::Error,
    },
}

impl PlanError {
    /// Builds an [`PlanError::Invalid`].
    pub(crate) fn invalid(
        origin: &str,
        line: Option<usize>,
        key: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        PlanError::Invalid {
            origin: origin.to_string(),
            line,
            key: key.into(),
            message: message.into(),
        }
    }

    /// The origin (file path or `command line`).
    pub fn origin(&self) -> &str {
        match self {
            PlanError::Invalid { origin, .. }
            | PlanError::Syntax { origin, .. }
            | PlanError::Io { origin, .. } => origin,
        }
    }

    /// The 1-based line, when known.
    pub fn line(&self) -> Option<usize> {
        match self {
            PlanError::Invalid { line, .. }
            | PlanError::Syntax { line, .. }
            | PlanError::Io { line, .. } => *line,
        }
    }

    /// The key to blame, when there is one.
    pub fn key(&self) -> Option<&str> {
        match self {
            PlanError::Invalid { key, .. } | PlanError::Io { key, .. } => Some(key),
            PlanError::Syntax { .. } => None,
        }
    }
}

/// `origin` or `origin:line`.
struct Location<'a>(&'a str, Option<usize>);

impl fmt::Display for Location<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.1 {
            Some(line) => write!(f, "{}:{}", self.0, line),
            None => f.write_str(self.0),
        }
    }
}

/// 1-based line of byte offset `pos` in `text`.
pub(crate) fn line_of(text: &str, pos: usize) -> usize {
    let end = pos.min(text.len());
    1 + text.as_bytes()[..end].iter().filter(|&&c| c == b'\n').count()
}

/// Levenshtein distance with adjacent transpositions (optimal string alignment), on chars,
/// case-insensitive.
fn edit_distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.to_lowercase().chars().collect();
    let b: Vec<char> = b.to_lowercase().chars().collect();
    let (n, m) = (a.len(), b.len());
    let mut d = vec![vec![0usize; m + 1]; n + 1];
    for (i, row) in d.iter_mut().enumerate() {
        row[0] = i;
    }
    for (j, cell) in d[0].iter_mut().enumerate() {
        *cell = j;
    }
    for i in 1..=n {
        for j in 1..=m {
            let cost = usize::from(a[i - 1] != b[j - 1]);
            let mut v = (d[i - 1][j] + 1).min(d[i][j - 1] + 1).min(d[i - 1][j - 1] + cost);
            if i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] {
                v = v.min(d[i - 2][j - 2] + 1);
            }
            d[i][j] = v;
        }
    }
    d[n][m]
}

/// The closest candidate to `word`, if it is close enough to be a likely typo.
pub(crate) fn suggest<'a>(word: &str, candidates: &[&'a str]) -> Option<&'a str> {
    let limit = match word.chars().count() {
        0..=3 => 1,
        4..=6 => 2,
        _ => 3,
    };
    let close = candidates
        .iter()
        .map(|c| (edit_distance(word, c), *c))
        .filter(|(d, _)| *d <= limit)
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c);
    // A shortened key (`transient` for `transient_periods`) is a likely slip too.
    close.or_else(|| {
        let w = word.to_lowercase();
        (w.len() >= 4)
            .then(|| candidates.iter().find(|c| c.to_lowercase().starts_with(&w)).copied())
            .flatten()
    })
}

/// "unknown key `x` (did you mean `y`?)" or "unknown key `x`; expected one of: …".
pub(crate) fn unknown_key_message(word: &str, candidates: &[&str]) -> String {
    match suggest(word, candidates) {
        Some(s) => format!("unknown key `{word}` (did you mean `{s}`?)"),
        None => format!("unknown key `{word}`; expected one of: {}", candidates.join(", ")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distances() {
        assert_eq!(edit_distance("omega", "omega"), 0);
        assert_eq!(edit_distance("omgea", "omega"), 1);
        assert_eq!(edit_distance("kapa_y1", "kappa_y1"), 1);
        assert_eq!(edit_distance("i1", "I1"), 0);
        assert_eq!(edit_distance("", "abc"), 3);
    }

    #[test]
    fn suggestions() {
        assert_eq!(suggest("omgea", &["omega", "backlash"]), Some("omega"));
        assert_eq!(suggest("zzzzzz", &["omega", "backlash"]), None);
        assert_eq!(
            suggest("transient", &["transient_periods", "record_periods"]),
            Some("transient_periods")
        );
    }

    #[test]
    fn display_has_origin_line_key() {
        let e = PlanError::invalid("a.toml", Some(7), "grid.omega.count", "must be >= 1, got 0");
        assert_eq!(e.to_string(), "a.toml:7: grid.omega.count: must be >= 1, got 0");
        let e = PlanError::invalid("a.json", None, "b", "bad");
        assert_eq!(e.to_string(), "a.json: b: bad");
    }

    #[test]
    fn lines() {
        assert_eq!(line_of("a\nb\nc", 0), 1);
        assert_eq!(line_of("a\nb\nc", 2), 2);
        assert_eq!(line_of("a\nb\nc", 99), 3);
    }
}
