//! The YAML that calibration files use, and no more.
//!
//! OpenCV's FileStorage writes `%YAML:1.0`, which general YAML parsers reject, and tags
//! matrices `!!opencv-matrix`; ROS camera_info files are plain block mappings. Both use
//! only block mappings (nested by indentation), scalars, and flow sequences
//! (`[ 1., 0., ... ]`, possibly over several lines). This parser reads exactly that,
//! ignores tags and comments, and refuses anything else (block sequences, anchors,
//! multi-line scalars) with the line number, rather than guessing.
//!
//! The parser recurses once per level of nesting, so the depth is capped at
//! [`MAX_DEPTH`]: a calibration needs three levels, and a file nested 50000 deep must be an
//! error, not a stack overflow. Work is linear in the size of the text.

use std::collections::HashSet;
use std::fmt;

/// The deepest nesting of mappings and sequences accepted.
pub const MAX_DEPTH: usize = 64;

/// A parsed value.
#[derive(Debug, Clone, PartialEq)]
pub enum Node {
    /// A plain or quoted scalar, as text.
    Scalar(String),
    /// A flow sequence.
    Seq(Vec<Node>),
    /// A mapping, in file order.
    Map(Vec<(String, Node)>),
}

impl Node {
    /// The value under `key`, if this is a mapping that has it.
    pub fn get(&self, key: &str) -> Option<&Node> {
        match self {
            Node::Map(entries) => entries.iter().find(|(k, _)| k == key).map(|(_, v)| v),
            _ => None,
        }
    }

    /// The scalar text, if this is a scalar.
    pub fn as_scalar(&self) -> Option<&str> {
        match self {
            Node::Scalar(s) => Some(s),
            _ => None,
        }
    }
}

/// A syntax error with its line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct YamlError {
    /// 1-based line number.
    pub line: usize,
    /// What is wrong.
    pub reason: String,
}

impl fmt::Display for YamlError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "line {}: {}", self.line, self.reason)
    }
}

struct Line<'a> {
    number: usize,
    indent: usize,
    text: &'a str,
}

/// Parses a document into its top-level mapping.
pub fn parse(text: &str) -> Result<Node, YamlError> {
    let mut lines = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let number = i + 1;
        let content = strip_comment(raw);
        let trimmed = content.trim_end();
        if trimmed.trim().is_empty() {
            continue;
        }
        let t = trimmed.trim_start();
        if t.starts_with('%') || t == "---" || t == "..." {
            continue;
        }
        if trimmed.starts_with('\t') {
            return Err(YamlError {
                line: number,
                reason: "tabs are not allowed for indentation".into(),
            });
        }
        lines.push(Line {
            number,
            indent: trimmed.len() - t.len(),
            text: t,
        });
    }
    let mut pos = 0;
    let indent = lines.first().map(|l| l.indent).unwrap_or(0);
    let node = parse_block(&lines, &mut pos, indent, 1)?;
    if let Some(l) = lines.get(pos) {
        return Err(YamlError {
            line: l.number,
            reason: "unexpected indentation".into(),
        });
    }
    Ok(node)
}

/// Removes a `#` comment that is outside quotes and at a word start.
fn strip_comment(line: &str) -> &str {
    let mut quote = None;
    let mut prev_space = true;
    for (i, c) in line.char_indices() {
        match (quote, c) {
            (None, '"') | (None, '\'') => quote = Some(c),
            (Some(q), c) if c == q => quote = None,
            (None, '#') if prev_space => return &line[..i],
            _ => {}
        }
        prev_space = c.is_whitespace();
    }
    line
}

fn too_deep(line: usize) -> YamlError {
    YamlError {
        line,
        reason: format!("nested deeper than {MAX_DEPTH} levels"),
    }
}

/// The mapping indented by `indent`, itself at nesting level `depth` (the top is 1).
fn parse_block(
    lines: &[Line<'_>],
    pos: &mut usize,
    indent: usize,
    depth: usize,
) -> Result<Node, YamlError> {
    if depth > MAX_DEPTH {
        return Err(too_deep(lines[*pos].number));
    }
    let mut entries: Vec<(String, Node)> = Vec::new();
    let mut keys = HashSet::new();
    while let Some(line) = lines.get(*pos) {
        if line.indent < indent {
            break;
        }
        if line.indent > indent {
            return Err(YamlError {
                line: line.number,
                reason: "unexpected indentation".into(),
            });
        }
        let err = |reason: &str| YamlError {
            line: line.number,
            reason: reason.to_string(),
        };
        if line.text.starts_with("- ") || line.text == "-" {
            return Err(err(
                "block sequences (`- item`) are not supported in calibration files",
            ));
        }
        let (key, rest) = split_key(line.text).ok_or_else(|| err("expected `key: value`"))?;
        if !keys.insert(key.clone()) {
            return Err(err(&format!("key `{key}` appears twice")));
        }
        *pos += 1;
        let rest = strip_tags(rest);
        let value = if rest.is_empty() {
            match lines.get(*pos) {
                Some(next) if next.indent > indent => {
                    parse_block(lines, pos, next.indent, depth + 1)?
                }
                _ => Node::Scalar(String::new()),
            }
        } else if rest.starts_with('[') || rest.starts_with('{') {
            // A flow collection may continue on the following lines until it closes.
            let mut text = rest.to_string();
            let mut balance = Balance::default();
            balance.feed(rest);
            while !balance.closed() {
                let next = lines
                    .get(*pos)
                    .ok_or_else(|| err(&format!("`{key}`: unclosed `{}`", &rest[..1])))?;
                text.push(' ');
                text.push_str(next.text);
                balance.feed(next.text);
                *pos += 1;
            }
            let mut chars = Flow {
                s: text.as_bytes(),
                i: 0,
                line: line.number,
                depth,
            };
            let v = chars.value()?;
            chars.skip_ws();
            if chars.i != chars.s.len() {
                return Err(err(&format!("`{key}`: text after the closing bracket")));
            }
            v
        } else if rest.starts_with('&') || rest.starts_with('*') {
            return Err(err("anchors and aliases are not supported"));
        } else if rest.starts_with('|') || rest.starts_with('>') {
            return Err(err("block scalars are not supported"));
        } else {
            Node::Scalar(unquote(rest).map_err(|r| err(&r))?)
        };
        entries.push((key, value));
    }
    Ok(Node::Map(entries))
}

/// `key: rest` (key possibly quoted) -> (key, rest).
fn split_key(text: &str) -> Option<(String, &str)> {
    if let Some(q) = text.chars().next().filter(|c| *c == '"' || *c == '\'') {
        let end = text[1..].find(q)? + 1;
        let key = text[1..end].to_string();
        let rest = text[end + 1..].trim_start().strip_prefix(':')?;
        return Some((key, rest.trim()));
    }
    // The key ends at the first `:` followed by a space or the end of the line.
    let bytes = text.as_bytes();
    for i in 0..bytes.len() {
        if bytes[i] == b':' && (i + 1 == bytes.len() || bytes[i + 1] == b' ') {
            let key = text[..i].trim();
            if key.is_empty() {
                return None;
            }
            return Some((key.to_string(), text[i + 1..].trim()));
        }
    }
    None
}

/// Drops leading `!tag` / `!!tag` tokens.
fn strip_tags(mut rest: &str) -> &str {
    while rest.starts_with('!') {
        rest = rest
            .split_once(' ')
            .map(|(_, r)| r.trim_start())
            .unwrap_or("");
    }
    rest
}

/// Whether a flow collection fed to it line by line has closed (each line is read once).
#[derive(Default)]
struct Balance {
    depth: i64,
    quote: Option<char>,
}

impl Balance {
    fn feed(&mut self, text: &str) {
        for c in text.chars() {
            match (self.quote, c) {
                (None, '"') | (None, '\'') => self.quote = Some(c),
                (Some(q), c) if c == q => self.quote = None,
                (None, '[') | (None, '{') => self.depth += 1,
                (None, ']') | (None, '}') => self.depth -= 1,
                _ => {}
            }
        }
    }

    fn closed(&self) -> bool {
        self.depth <= 0 && self.quote.is_none()
    }
}

fn unquote(s: &str) -> Result<String, String> {
    let s = s.trim();
    for q in ['"', '\''] {
        if let Some(inner) = s.strip_prefix(q) {
            return inner
                .strip_suffix(q)
                .map(str::to_string)
                .ok_or_else(|| "unterminated quoted scalar".to_string());
        }
    }
    Ok(s.to_string())
}

struct Flow<'a> {
    s: &'a [u8],
    i: usize,
    line: usize,
    /// The nesting level of the value being read.
    depth: usize,
}

impl Flow<'_> {
    fn err(&self, reason: &str) -> YamlError {
        YamlError {
            line: self.line,
            reason: reason.to_string(),
        }
    }

    fn skip_ws(&mut self) {
        while self.i < self.s.len() && self.s[self.i].is_ascii_whitespace() {
            self.i += 1;
        }
    }

    /// One value at the next nesting level.
    fn value(&mut self) -> Result<Node, YamlError> {
        self.depth += 1;
        if self.depth > MAX_DEPTH {
            return Err(too_deep(self.line));
        }
        let v = self.value_here();
        self.depth -= 1;
        v
    }

    fn value_here(&mut self) -> Result<Node, YamlError> {
        self.skip_ws();
        // Tags (`!!opencv-matrix`) are skipped.
        while self.s.get(self.i) == Some(&b'!') {
            while self.i < self.s.len() && !self.s[self.i].is_ascii_whitespace() {
                self.i += 1;
            }
            self.skip_ws();
        }
        match self.s.get(self.i) {
            Some(b'[') => {
                self.i += 1;
                let mut items = Vec::new();
                loop {
                    self.skip_ws();
                    if self.s.get(self.i) == Some(&b']') {
                        self.i += 1;
                        return Ok(Node::Seq(items));
                    }
                    items.push(self.value()?);
                    self.skip_ws();
                    match self.s.get(self.i) {
                        Some(b',') => self.i += 1,
                        Some(b']') => {}
                        _ => return Err(self.err("expected `,` or `]` in a sequence")),
                    }
                }
            }
            Some(b'{') => {
                self.i += 1;
                let mut entries = Vec::new();
                loop {
                    self.skip_ws();
                    if self.s.get(self.i) == Some(&b'}') {
                        self.i += 1;
                        return Ok(Node::Map(entries));
                    }
                    let key = self.scalar(true)?;
                    self.skip_ws();
                    if self.s.get(self.i) != Some(&b':') {
                        return Err(self.err("expected `:` in a mapping"));
                    }
                    self.i += 1;
                    let v = self.value()?;
                    entries.push((key, v));
                    self.skip_ws();
                    match self.s.get(self.i) {
                        Some(b',') => self.i += 1,
                        Some(b'}') => {}
                        _ => return Err(self.err("expected `,` or `}` in a mapping")),
                    }
                }
            }
            Some(_) => Ok(Node::Scalar(self.scalar(false)?)),
            None => Err(self.err("missing value")),
        }
    }

    fn scalar(&mut self, is_key: bool) -> Result<String, YamlError> {
        self.skip_ws();
        if let Some(&q) = self.s.get(self.i).filter(|c| **c == b'"' || **c == b'\'') {
            let start = self.i + 1;
            let end = self.s[start..]
                .iter()
                .position(|c| *c == q)
                .ok_or_else(|| self.err("unterminated quoted scalar"))?;
            self.i = start + end + 1;
            return Ok(String::from_utf8_lossy(&self.s[start..start + end]).into_owned());
        }
        let start = self.i;
        while let Some(&c) = self.s.get(self.i) {
            if c == b',' || c == b']' || c == b'}' || (is_key && c == b':') {
                break;
            }
            self.i += 1;
        }
        let text = String::from_utf8_lossy(&self.s[start..self.i])
            .trim()
            .to_string();
        if text.is_empty() {
            return Err(self.err("empty item"));
        }
        Ok(text)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_opencv_filestorage() {
        let doc = "%YAML:1.0\n---\nK1: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 5.2e+02, 0., 3.2e+02, 0.,\n       5.2e+02, 2.4e+02, 0., 0., 1. ]\nimage_width: 320 # px\nname: \"left # cam\"\n";
        let n = parse(doc).unwrap();
        let k1 = n.get("K1").unwrap();
        assert_eq!(k1.get("rows").unwrap().as_scalar(), Some("3"));
        match k1.get("data").unwrap() {
            Node::Seq(items) => {
                assert_eq!(items.len(), 9);
                assert_eq!(items[8], Node::Scalar("1.".into()));
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(n.get("image_width").unwrap().as_scalar(), Some("320"));
        assert_eq!(n.get("name").unwrap().as_scalar(), Some("left # cam"));
    }

    #[test]
    fn reads_flow_maps_and_empty_values() {
        let n = parse("a: { rows: 1, cols: 2, data: [1, 2] }\nb:\nc: []\n").unwrap();
        assert_eq!(
            n.get("a").unwrap().get("cols").unwrap().as_scalar(),
            Some("2")
        );
        assert_eq!(n.get("b").unwrap().as_scalar(), Some(""));
        assert_eq!(n.get("c").unwrap(), &Node::Seq(vec![]));
    }

    #[test]
    fn nesting_is_capped_without_exhausting_the_stack() {
        let flow = |open: &str, close: &str, n: usize| {
            format!("x: 1\nK1: {}{}\n", open.repeat(n), close.repeat(n))
        };
        for doc in [
            flow("[", "]", 50_000),
            flow("{a: ", "}", 50_000),
            flow("!!t [", "]", 50_000),
            flow("[", "]", 64),
        ] {
            let err = parse(&doc).unwrap_err();
            assert_eq!(err.to_string(), "line 2: nested deeper than 64 levels");
        }
        // The top mapping is level 1, so a key's value may open 63 more.
        assert!(parse(&flow("[", "]", 63)).is_ok());
        let block =
            |n: usize| -> String { (0..n).map(|i| format!("{}k:\n", " ".repeat(i))).collect() };
        assert!(parse(&block(64)).is_ok());
        let err = parse(&block(65)).unwrap_err();
        assert_eq!(err.to_string(), "line 65: nested deeper than 64 levels");
    }

    #[test]
    fn a_long_flow_sequence_over_many_lines_is_read_in_linear_time() {
        let n = 200_000;
        let doc = format!("data: [\n{}0 ]\n", "0,\n".repeat(n));
        let start = std::time::Instant::now();
        match parse(&doc).unwrap().get("data").unwrap() {
            Node::Seq(items) => assert_eq!(items.len(), n + 1),
            other => panic!("{other:?}"),
        }
        assert!(start.elapsed().as_secs() < 5, "{:?}", start.elapsed());
    }

    #[test]
    fn refuses_what_it_does_not_understand_with_the_line() {
        let cases = [
            ("a: 1\n  b: 2\n", 2),
            ("a:\n  - 1\n", 2),
            ("a: [1, 2\n", 1),
            ("a: 1\na: 2\n", 2),
            ("just text\n", 1),
            ("a: &x 1\n", 1),
            ("a: [1 2]]\n", 1),
            ("\ta: 1\n", 1),
        ];
        for (doc, line) in cases {
            let err = parse(doc).unwrap_err();
            assert_eq!(err.line, line, "{doc:?}: {err}");
        }
    }
}
