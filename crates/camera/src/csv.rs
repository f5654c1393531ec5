//! The little CSV this crate writes and reads (RFC 4180 quoting, one record per line).
//!
//! A dependency for three columns of numbers and a decision word is not worth it, but
//! the run loop may put any text in its columns, so quoting is done properly: fields
//! holding a comma, a quote or a line break are quoted, quotes doubled.

/// Appends one record, with the line break.
pub(crate) fn write_record<S: AsRef<str>>(out: &mut String, fields: &[S]) {
    for (i, f) in fields.iter().enumerate() {
        if i > 0 {
            out.push(',');
        }
        let f = f.as_ref();
        if f.contains([',', '"', '\n', '\r']) {
            out.push('"');
            out.push_str(&f.replace('"', "\"\""));
            out.push('"');
        } else {
            out.push_str(f);
        }
    }
    out.push('\n');
}

/// Splits a whole file into records. Returns `(line number, fields)` per record, or the
/// line number and reason of the first malformed one.
/// Records with the line each starts on.
pub(crate) type Records = Vec<(usize, Vec<String>)>;

pub(crate) fn parse(text: &str) -> Result<Records, (usize, String)> {
    let mut records = Vec::new();
    let mut chars = text.chars().peekable();
    let mut line = 1;
    while chars.peek().is_some() {
        let start_line = line;
        let mut fields = Vec::new();
        let mut field = String::new();
        let mut quoted = false;
        let mut at_field_start = true;
        loop {
            let Some(c) = chars.next() else {
                if quoted {
                    return Err((start_line, "unterminated quoted field".into()));
                }
                fields.push(std::mem::take(&mut field));
                break;
            };
            if quoted {
                match c {
                    '"' if chars.peek() == Some(&'"') => {
                        chars.next();
                        field.push('"');
                    }
                    '"' => {
                        quoted = false;
                        match chars.peek() {
                            None | Some(',') | Some('\n') | Some('\r') => {}
                            Some(_) => {
                                return Err((line, "text after a closing quote".into()));
                            }
                        }
                    }
                    '\n' => {
                        line += 1;
                        field.push(c);
                    }
                    _ => field.push(c),
                }
                continue;
            }
            match c {
                '"' if at_field_start => {
                    quoted = true;
                    at_field_start = false;
                }
                ',' => {
                    fields.push(std::mem::take(&mut field));
                    at_field_start = true;
                }
                '\r' if chars.peek() == Some(&'\n') => {}
                '\n' => {
                    line += 1;
                    fields.push(std::mem::take(&mut field));
                    break;
                }
                _ => {
                    field.push(c);
                    at_field_start = false;
                }
            }
        }
        if !(fields.len() == 1 && fields[0].is_empty()) {
            records.push((start_line, fields));
        }
    }
    Ok(records)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_awkward_fields() {
        let rows = vec![
            vec![
                "a".to_string(),
                "b,c".into(),
                "say \"hi\"".into(),
                "".into(),
            ],
            vec!["two\nlines".into(), "x".into(), "y".into(), "z".into()],
        ];
        let mut s = String::new();
        for r in &rows {
            write_record(&mut s, r);
        }
        let parsed = parse(&s).unwrap();
        assert_eq!(
            parsed.iter().map(|(_, f)| f.clone()).collect::<Vec<_>>(),
            rows
        );
        assert_eq!(parsed[1].0, 2);
    }

    #[test]
    fn crlf_and_blank_lines_are_accepted() {
        let parsed = parse("a,b\r\n\r\nc,d\n").unwrap();
        assert_eq!(parsed.len(), 2);
        assert_eq!(parsed[1], (3, vec!["c".to_string(), "d".to_string()]));
    }

    #[test]
    fn malformed_quotes_are_errors_with_the_line() {
        assert_eq!(parse("a,b\n\"open\n").unwrap_err().0, 2);
        assert!(parse("\"x\"y,z\n").is_err());
    }
}
