//! Error locations: the line, column and key path (`link 3 "C": key
//! cylinder.bore_mm`) of a TOML byte span, and serde's messages reworded in
//! the boom file's terms.

use super::schema::LinkSpec;

/// 1-based line and column (in characters) of byte offset `at` in `text`.
pub(super) fn line_col(text: &str, at: usize) -> (usize, usize) {
    let at = at.min(text.len());
    // Step back to a char boundary (spans are byte offsets from the parser).
    let mut at = at;
    while !text.is_char_boundary(at) {
        at -= 1;
    }
    let before = &text[..at];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |p| p + 1);
    let col = before[line_start..].chars().count() + 1;
    (line, col)
}

/// One step of a key path: a table key or an array index.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum PathStep {
    Key(String),
    Index(usize),
}

/// The deepest key path in `table` whose key or value span covers `span`.
///
/// Every node is visited: the span of an array-of-tables item or a `[table]`
/// is only its header, so a parent need not cover its children.
pub(super) fn locate(
    table: &toml::de::DeTable<'_>,
    span: &std::ops::Range<usize>,
) -> Vec<PathStep> {
    let mut best = Vec::new();
    let mut path = Vec::new();
    locate_in_table(table, span, &mut path, &mut best);
    best
}

fn covers(outer: &std::ops::Range<usize>, inner: &std::ops::Range<usize>) -> bool {
    outer.start <= inner.start && inner.end <= outer.end && outer.start < outer.end
}

fn locate_in_table(
    table: &toml::de::DeTable<'_>,
    span: &std::ops::Range<usize>,
    path: &mut Vec<PathStep>,
    best: &mut Vec<PathStep>,
) {
    for (k, v) in table.iter() {
        path.push(PathStep::Key(k.get_ref().to_string()));
        if (covers(&k.span(), span) || covers(&v.span(), span)) && path.len() > best.len() {
            *best = path.clone();
        }
        locate_in_value(v.get_ref(), span, path, best);
        path.pop();
    }
}

fn locate_in_value(
    value: &toml::de::DeValue<'_>,
    span: &std::ops::Range<usize>,
    path: &mut Vec<PathStep>,
    best: &mut Vec<PathStep>,
) {
    match value {
        toml::de::DeValue::Table(t) => locate_in_table(t, span, path, best),
        toml::de::DeValue::Array(a) => {
            for (i, item) in a.iter().enumerate() {
                path.push(PathStep::Index(i));
                if covers(&item.span(), span) && path.len() > best.len() {
                    *best = path.clone();
                }
                locate_in_value(item.get_ref(), span, path, best);
                path.pop();
            }
        }
        _ => {}
    }
}

/// The `name` of `links[index]` in the raw table, if it is a string.
fn raw_link_name(table: &toml::de::DeTable<'_>, index: usize) -> Option<String> {
    let links = table.iter().find(|(k, _)| k.get_ref() == "links")?.1;
    let link = links.get_ref().as_array()?.get(index)?;
    let t = link.get_ref().as_table()?;
    let name = t.iter().find(|(k, _)| k.get_ref() == "name")?.1;
    name.get_ref().as_str().map(str::to_string)
}

/// `link 3 "C": key cylinder.bore_mm` or `key hydraulics.supply_bar`, from a
/// key path (the link named as [`LinkSpec::display_name`] does).
pub(super) fn describe_path(table: &toml::de::DeTable<'_>, path: &[PathStep]) -> String {
    let mut out = String::new();
    let mut rest = path;
    if let [PathStep::Key(k), PathStep::Index(i), tail @ ..] = path
        && k == "links"
    {
        let name = raw_link_name(table, *i).unwrap_or_default();
        out = LinkSpec {
            name,
            ..LinkSpec::placeholder()
        }
        .display_name(*i);
        rest = tail;
    }
    let mut key = String::new();
    for step in rest {
        match step {
            PathStep::Key(k) => {
                if !key.is_empty() {
                    key.push('.');
                }
                key.push_str(k);
            }
            PathStep::Index(i) => key.push_str(&format!("[{i}]")),
        }
    }
    match (out.is_empty(), key.is_empty()) {
        (true, true) => String::new(),
        (true, false) => format!("key {key}"),
        (false, true) => out,
        (false, false) => format!("{out}: key {key}"),
    }
}

/// Rewrites serde's wording into the boom file's (keys, not fields), and
/// moves a missing or unknown key's name into the key path.
pub(super) fn reword(msg: &str, path: &mut Vec<PathStep>) -> String {
    let msg = msg.trim();
    let backticked = |s: &str| -> Option<String> {
        let start = s.find('`')? + 1;
        let end = start + s[start..].find('`')?;
        Some(s[start..end].to_string())
    };
    if let Some(rest) = msg.strip_prefix("missing field ") {
        if let Some(k) = backticked(rest) {
            path.push(PathStep::Key(k));
        }
        return "required key is missing".to_string();
    }
    if let Some(rest) = msg.strip_prefix("unknown field ") {
        let key = backticked(rest);
        if let Some(k) = &key
            && path.last() != Some(&PathStep::Key(k.clone()))
        {
            path.push(PathStep::Key(k.clone()));
        }
        let expected = rest.split_once(", expected ").map(|x| x.1).unwrap_or("");
        return format!(
            "unknown key (expected {})",
            expected.replace("one of ", "one of: ")
        );
    }
    if msg.contains("untagged enum PerJoint") {
        return "expected a number or an array of numbers (one per link)".to_string();
    }
    msg.replace("invalid type: ", "wrong type: found ")
        .replace("expected f64", "expected a number")
        .replace("expected usize", "expected a whole number >= 0")
}
