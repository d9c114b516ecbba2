//! A scenario's `name` is text from the file: it becomes part of a folder name
//! ([`folder_name`]) and is printed to terminals and drawn into titles ([`printable`]), so neither
//! may take it as it is (`../../x` would leave `runs/`, `a/b` would nest, a NUL would make the
//! path unusable, an ANSI escape would reach the terminal raw).

/// The longest folder name made from a scenario's name, characters.
pub const MAX_FOLDER_NAME: usize = 64;

/// `name` as one safe path component: only `A-Z a-z 0-9 . _ -` (any other character, `/` and
/// NUL among them, becomes `_`), not starting with `.` (no `..`, no hidden folder), at most
/// [`MAX_FOLDER_NAME`] characters, and `scenario` when nothing is left.
pub fn folder_name(name: &str) -> String {
    let mut out: String = name
        .chars()
        .take(MAX_FOLDER_NAME)
        .map(|c| if c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-') { c } else { '_' })
        .collect();
    if out.starts_with('.') {
        out.replace_range(..1, "_");
    }
    if out.is_empty() { "scenario".into() } else { out }
}

/// `name` with every control character escaped (`\u{1b}`, `\n`, `\0`), and every bidirectional
/// formatting character too (U+202E, the right-to-left override, would show a text reversed), so
/// that printing it cannot move the cursor, recolour or clear a terminal, reorder what follows,
/// nor put a character into an SVG title that XML forbids; other characters are kept.
pub fn printable(name: &str) -> String {
    name.chars()
        .map(|c| if c.is_control() || is_bidi_control(c) { c.escape_default().to_string() } else { c.to_string() })
        .collect()
}

/// The Unicode bidirectional formatting characters (embeddings, overrides, isolates, marks).
fn is_bidi_control(c: char) -> bool {
    matches!(c, '\u{061C}' | '\u{200E}' | '\u{200F}' | '\u{202A}'..='\u{202E}' | '\u{2066}'..='\u{2069}')
}

/// Text of several lines (a parse error quoting the file) with every control character but the
/// line break escaped, as [`printable`] does.
pub fn printable_lines(text: &str) -> String {
    text.split('\n').map(printable).collect::<Vec<_>>().join("\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_become_one_safe_component_and_print_escaped() {
        assert_eq!(folder_name("paper-section-4"), "paper-section-4");
        assert_eq!(folder_name("../../../tmp/x"), "_._.._.._tmp_x");
        assert_eq!(folder_name("a/b/c"), "a_b_c");
        assert_eq!(folder_name(".."), "_.");
        assert_eq!(folder_name("nul\0here"), "nul_here");
        assert_eq!(folder_name("\u{1b}[31mred"), "__31mred");
        assert_eq!(folder_name("héllo wörld"), "h_llo_w_rld");
        assert_eq!(folder_name(""), "scenario");
        assert_eq!(folder_name(&"x".repeat(300)).len(), MAX_FOLDER_NAME);
        assert_eq!(printable("\u{1b}[2Jgone\0\n"), "\\u{1b}[2Jgone\\u{0}\\n");
        assert_eq!(printable("héllo"), "héllo");
        assert_eq!(printable("abc\u{202E}fed"), "abc\\u{202e}fed");
        assert_eq!(printable("\u{2066}x\u{2069}"), "\\u{2066}x\\u{2069}");
        assert_eq!(printable_lines("1 | name = \"\u{1b}[2J\"\n  |   ^"), "1 | name = \"\\u{1b}[2J\"\n  |   ^");
    }
}
