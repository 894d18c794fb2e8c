//! "Did you mean": the closest declared name to a misspelt one.

/// The candidate closest to `name` by edit distance, if it is close enough to be a likely typo
/// (at most 2 edits, and fewer edits than `name` has characters).
pub fn closest(name: &str, candidates: impl Iterator<Item = String>) -> Option<String> {
    let len = name.chars().count();
    candidates
        .map(|c| (edit_distance(name, &c), c))
        .filter(|(d, _)| *d <= 2 && *d < len)
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c)
}

/// "; did you mean `x`?" when a known name is close to `name`, else nothing.
pub fn hint(name: &str, known: &[String]) -> String {
    closest(name, known.iter().cloned())
        .map(|g| format!("; did you mean `{g}`?"))
        .unwrap_or_default()
}

/// `unknown {what} `{name}`` followed by a suggestion or by the list of known names.
pub fn unknown(what: &str, name: &str, known: &[String]) -> String {
    match closest(name, known.iter().cloned()) {
        Some(guess) => format!("unknown {what} `{name}`; did you mean `{guess}`?"),
        None if known.is_empty() => format!("unknown {what} `{name}`; none is declared"),
        None if known.len() <= 12 => {
            format!(
                "unknown {what} `{name}`; expected one of: {}",
                known.join(", ")
            )
        }
        None => format!(
            "unknown {what} `{name}`; expected one of: {}, … ({} in all)",
            known[..12].join(", "),
            known.len()
        ),
    }
}

/// Levenshtein distance (insertions, deletions, substitutions).
pub fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diagonal = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let substitution = diagonal + usize::from(ca != cb);
            diagonal = row[j + 1];
            row[j + 1] = substitution.min(row[j] + 1).min(diagonal + 1);
        }
    }
    row[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn suggestions() {
        let known: Vec<String> = ["head", "torso", "arm"].map(String::from).to_vec();
        assert_eq!(
            unknown("link", "haed", &known),
            "unknown link `haed`; did you mean `head`?"
        );
        assert_eq!(
            unknown("link", "xyz", &known),
            "unknown link `xyz`; expected one of: head, torso, arm"
        );
        assert_eq!(
            unknown("link", "a", &[]),
            "unknown link `a`; none is declared"
        );
        assert_eq!(edit_distance("kitten", "sitting"), 3);
    }
}
