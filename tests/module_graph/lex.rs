//! Tokens of a Rust source file, as far as the module graph needs them:
//! identifiers, string literals (for `path` attributes) and punctuation, each
//! with its line. Comments (doc comments included, so intra-doc links are no
//! edges), character literals, lifetimes and numbers leave no token.

/// One token; `line` is 1-based.
#[derive(Debug, Clone, PartialEq)]
pub struct Token {
    pub kind: Kind,
    pub line: u32,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Kind {
    /// An identifier or keyword (`r#type` is given as `type`'s text `r#type`,
    /// which matches no keyword, as in Rust).
    Ident(String),
    /// A string literal's text (escapes left as written: only `path`
    /// attributes read it).
    Str(String),
    /// `::` as one token.
    PathSep,
    /// Any other punctuation character.
    Punct(char),
}

impl Token {
    pub fn is_ident(&self, text: &str) -> bool {
        matches!(&self.kind, Kind::Ident(s) if s == text)
    }

    pub fn is_punct(&self, c: char) -> bool {
        self.kind == Kind::Punct(c)
    }

    pub fn ident(&self) -> Option<&str> {
        match &self.kind {
            Kind::Ident(s) => Some(s),
            _ => None,
        }
    }
}

fn is_ident_start(c: char) -> bool {
    c == '_' || c.is_alphabetic()
}

fn is_ident_char(c: char) -> bool {
    c == '_' || c.is_alphanumeric()
}

/// Splits `src` into tokens. Never fails: an unterminated literal or comment
/// runs to the end of the file (rustc would reject the file anyway).
pub fn tokenize(src: &str) -> Vec<Token> {
    let chars: Vec<char> = src.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    let mut line = 1u32;
    // Counts the newlines in chars[from..to] into `line`.
    let advance = |from: usize, to: usize, line: &mut u32| {
        *line += chars[from..to.min(chars.len())]
            .iter()
            .filter(|&&c| c == '\n')
            .count() as u32;
    };
    while i < chars.len() {
        let c = chars[i];
        let next = chars.get(i + 1).copied();
        if c == '\n' {
            line += 1;
            i += 1;
        } else if c.is_whitespace() {
            i += 1;
        } else if c == '/' && next == Some('/') {
            while i < chars.len() && chars[i] != '\n' {
                i += 1;
            }
        } else if c == '/' && next == Some('*') {
            let start = i;
            let mut depth = 0usize;
            while i < chars.len() {
                if chars[i] == '/' && chars.get(i + 1) == Some(&'*') {
                    depth += 1;
                    i += 2;
                } else if chars[i] == '*' && chars.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    i += 1;
                }
            }
            advance(start, i, &mut line);
        } else if let Some(end) = raw_string_end(&chars, i) {
            let (text_start, text_end) = end.1;
            let text: String = chars[text_start..text_end].iter().collect();
            out.push(Token {
                kind: Kind::Str(text),
                line,
            });
            advance(i, end.0, &mut line);
            i = end.0;
        } else if c == '"' || (matches!(c, 'b' | 'c') && next == Some('"')) {
            let open = if c == '"' { i } else { i + 1 };
            let start_line = line;
            let mut j = open + 1;
            while j < chars.len() && chars[j] != '"' {
                j += if chars[j] == '\\' { 2 } else { 1 };
            }
            let text: String = chars[open + 1..j.min(chars.len())].iter().collect();
            advance(i, j, &mut line);
            out.push(Token {
                kind: Kind::Str(text),
                line: start_line,
            });
            i = j + 1;
        } else if c == '\'' || (c == 'b' && next == Some('\'')) {
            i = skip_char_or_lifetime(&chars, if c == 'b' { i + 1 } else { i });
        } else if c.is_ascii_digit() {
            while i < chars.len()
                && (is_ident_char(chars[i])
                    || (chars[i] == '.' && chars.get(i + 1).is_some_and(char::is_ascii_digit)))
            {
                i += 1;
            }
        } else if is_ident_start(c) {
            let start = i;
            if c == 'r' && next == Some('#') {
                i += 2;
            }
            while i < chars.len() && is_ident_char(chars[i]) {
                i += 1;
            }
            out.push(Token {
                kind: Kind::Ident(chars[start..i].iter().collect()),
                line,
            });
        } else if c == ':' && next == Some(':') {
            out.push(Token {
                kind: Kind::PathSep,
                line,
            });
            i += 2;
        } else {
            out.push(Token {
                kind: Kind::Punct(c),
                line,
            });
            i += 1;
        }
    }
    out
}

/// A raw string (`r"…"`, `r#"…"#`, `br…`, `cr…`) starting at `i`: the index
/// after it and the range of its text.
fn raw_string_end(chars: &[char], i: usize) -> Option<(usize, (usize, usize))> {
    let mut j = i;
    if matches!(chars.get(j), Some('b' | 'c')) {
        j += 1;
    }
    if chars.get(j) != Some(&'r') {
        return None;
    }
    // The character before must not continue an identifier (`bar"` is no raw string).
    if i > 0 && is_ident_char(chars[i - 1]) {
        return None;
    }
    j += 1;
    let hashes_start = j;
    while chars.get(j) == Some(&'#') {
        j += 1;
    }
    if chars.get(j) != Some(&'"') {
        return None;
    }
    let hashes = j - hashes_start;
    let text_start = j + 1;
    let mut k = text_start;
    while k < chars.len() {
        if chars[k] == '"' && (0..hashes).all(|h| chars.get(k + 1 + h) == Some(&'#')) {
            return Some((k + 1 + hashes, (text_start, k)));
        }
        k += 1;
    }
    Some((chars.len(), (text_start, chars.len())))
}

/// Skips a character literal (`'a'`, `'\n'`, `'\u{1F600}'`) or a lifetime or
/// label (`'a`, `'static`) whose quote is at `i`.
fn skip_char_or_lifetime(chars: &[char], i: usize) -> usize {
    let mut j = i + 1;
    if chars.get(j) == Some(&'\\') {
        j += 2;
        while j < chars.len() && chars[j] != '\'' {
            j += 1;
        }
        return j + 1;
    }
    if chars.get(j + 1) == Some(&'\'') {
        return j + 2;
    }
    while j < chars.len() && is_ident_char(chars[j]) {
        j += 1;
    }
    j
}
