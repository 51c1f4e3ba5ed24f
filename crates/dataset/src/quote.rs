//! Text from the user's files shown in messages: quoted, with characters one cannot see
//! named (`U+FEFF`) rather than escaped the way Rust source would write them (`\u{feff}`).

use std::fmt;

/// `text` in double quotes, as a user would read it: `"abc"`, `"say \"hi\""`. A character
/// that cannot be seen (a control character, a byte-order mark, a zero-width space, …) is
/// named in angle brackets: `"<U+FEFF>9"`, `"a<U+0009>b"`. Text without such characters
/// reads exactly as Rust's `{:?}` writes it.
pub fn quoted(text: &str) -> Quoted<'_> {
    Quoted(text)
}

/// See [`quoted`].
#[derive(Debug, Clone, Copy)]
pub struct Quoted<'a>(&'a str);

/// Whether `c` is one `{:?}` escapes although it is not `"` or `\`: the characters one
/// cannot see (controls, formats such as U+FEFF, unassigned or private ones, …).
fn invisible(c: char) -> bool {
    c != '"' && c != '\\' && c != '\'' && {
        let mut e = c.escape_debug();
        e.next() == Some('\\')
    }
}

impl fmt::Display for Quoted<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if !self.0.chars().any(invisible) {
            return write!(f, "{:?}", self.0);
        }
        f.write_str("\"")?;
        for c in self.0.chars() {
            match c {
                '"' => f.write_str("\\\"")?,
                '\\' => f.write_str("\\\\")?,
                c if invisible(c) => write!(f, "<U+{:04X}>", u32::from(c))?,
                c => write!(f, "{c}")?,
            }
        }
        f.write_str("\"")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ordinary_text_reads_as_debug_and_invisible_characters_are_named() {
        for s in ["abc", "nan", "", "say \"hi\"", "a\\b", "é ü 猫", "it's"] {
            assert_eq!(quoted(s).to_string(), format!("{s:?}"), "{s}");
        }
        assert_eq!(quoted("\u{feff}9").to_string(), "\"<U+FEFF>9\"");
        assert_eq!(
            quoted("a\tb\r\n").to_string(),
            "\"a<U+0009>b<U+000D><U+000A>\""
        );
        assert_eq!(quoted("x\u{200b}\"").to_string(), "\"x<U+200B>\\\"\"");
        assert_eq!(quoted("\u{0}").to_string(), "\"<U+0000>\"");
    }
}
