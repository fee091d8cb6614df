//! Comma-separated tables, as `bdrate`, `plot --compare` and `eval --rate-points` read them and
//! `eval` writes `rd.csv`.
//!
//! The reader takes what spreadsheets and other tools write (RFC 4180): a UTF-8 byte-order
//! mark, CRLF or LF line ends, fields in double quotes (which may hold commas, line breaks and
//! `""` for a quote), and spaces around fields. Blank lines, and lines starting with `#`
//! between records, are skipped. Each record keeps the line it starts on, so an error names the
//! line an editor shows. A table separated by semicolons or tabs (a spreadsheet's regional
//! setting) is named as such rather than read as one column.

use std::borrow::Cow;

/// A table: its header, lower-cased and trimmed, and its records.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Table {
    /// The column names, lower-cased, surrounding spaces removed.
    pub header: Vec<String>,
    /// The records after the header.
    pub rows: Vec<Row>,
}

/// One record.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Row {
    /// The line of the file the record starts on, from 1.
    pub line: usize,
    /// The fields, unquoted; an unquoted field's surrounding spaces removed.
    pub cells: Vec<String>,
}

impl Table {
    /// The position of the column named `name` (lower case), if any.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }
}

impl Row {
    /// Field `i`, or `None` where the record is shorter.
    pub fn get(&self, i: usize) -> Option<&str> {
        self.cells.get(i).map(String::as_str)
    }
}

/// Parses `text`; `what` names the file in errors ("bdrate", "rate points", a label).
pub fn parse(text: &str, what: &str) -> Result<Table, String> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut records = Records { rest: text, line: 1 };
    let Some(header) = records.next_record(what)? else {
        return Err(format!("{what}: empty CSV (no header line)"));
    };
    if let [only] = header.cells.as_slice() {
        for (sep, name) in [(';', "semicolons"), ('\t', "tabs")] {
            if only.contains(sep) {
                return Err(format!(
                    "{what}: line {}: the columns are separated by {name}; save the table as comma-separated",
                    header.line
                ));
            }
        }
    }
    let header = header.cells.iter().map(|h| h.trim().to_ascii_lowercase()).collect();
    let mut rows = Vec::new();
    while let Some(r) = records.next_record(what)? {
        rows.push(r);
    }
    Ok(Table { header, rows })
}

/// `s` as one field of a written record: quoted where a reader would otherwise split it, lose
/// its surrounding spaces or take it for a comment line.
pub fn field(s: &str) -> Cow<'_, str> {
    let plain =
        !s.contains([',', '"', '\n', '\r']) && s.trim() == s && !s.starts_with('#') && !s.starts_with('\u{feff}');
    if plain { Cow::Borrowed(s) } else { Cow::Owned(format!("\"{}\"", s.replace('"', "\"\""))) }
}

/// The records of a text, one at a time.
struct Records<'a> {
    rest: &'a str,
    /// The line `rest` starts on.
    line: usize,
}

impl Records<'_> {
    /// The next record, skipping blank and comment lines; `None` at the end.
    fn next_record(&mut self, what: &str) -> Result<Option<Row>, String> {
        loop {
            if self.rest.is_empty() {
                return Ok(None);
            }
            let end = self.rest.find('\n').map_or(self.rest.len(), |i| i + 1);
            let first = &self.rest[..end];
            if first.trim().is_empty() || first.starts_with('#') {
                self.rest = &self.rest[end..];
                self.line += 1;
                continue;
            }
            break;
        }
        let line = self.line;
        let mut cells = Vec::new();
        let mut chars = self.rest.char_indices().peekable();
        let mut cell = String::new();
        // Where the unread text starts once the record ends.
        let mut consumed = self.rest.len();
        loop {
            // Spaces before a field.
            while chars.peek().is_some_and(|&(_, c)| c == ' ' || c == '\t') {
                let (_, c) = chars.next().expect("peeked");
                cell.push(c);
            }
            if chars.peek().is_some_and(|&(_, c)| c == '"') {
                chars.next();
                cell.clear();
                loop {
                    match chars.next() {
                        None => return Err(format!("{what}: line {line}: a quoted field is not closed")),
                        Some((_, '"')) if chars.peek().is_some_and(|&(_, c)| c == '"') => {
                            chars.next();
                            cell.push('"');
                        }
                        Some((_, '"')) => break,
                        Some((_, c)) => {
                            if c == '\n' {
                                self.line += 1;
                            }
                            cell.push(c);
                        }
                    }
                }
                // Only spaces may follow the closing quote.
                while chars.peek().is_some_and(|&(_, c)| c == ' ' || c == '\t' || c == '\r') {
                    chars.next();
                }
                match chars.peek() {
                    None | Some(&(_, ',')) | Some(&(_, '\n')) => {}
                    Some(&(_, c)) => {
                        return Err(format!("{what}: line {}: `{c}` after a quoted field's closing quote", self.line));
                    }
                }
                cells.push(std::mem::take(&mut cell));
            } else {
                while let Some(&(_, c)) = chars.peek() {
                    if c == ',' || c == '\n' {
                        break;
                    }
                    cell.push(c);
                    chars.next();
                }
                cells.push(std::mem::take(&mut cell).trim().to_string());
            }
            match chars.next() {
                Some((_, ',')) => continue,
                Some((i, _)) => {
                    // The line feed ending the record.
                    consumed = i + 1;
                    break;
                }
                None => break,
            }
        }
        self.rest = &self.rest[consumed..];
        self.line += 1;
        Ok(Some(Row { line, cells }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cells(t: &Table) -> Vec<Vec<&str>> {
        t.rows.iter().map(|r| r.cells.iter().map(String::as_str).collect()).collect()
    }

    #[test]
    fn verify_plain_table() {
        let t = parse("Rate, D1_PSNR\n100,30\n\n# a comment\n200 , 33.5\n", "t").unwrap();
        assert_eq!(t.header, ["rate", "d1_psnr"]);
        assert_eq!(cells(&t), [["100", "30"], ["200", "33.5"]]);
        assert_eq!(t.rows.iter().map(|r| r.line).collect::<Vec<_>>(), [2, 5], "file lines");
        assert_eq!(t.column("d1_psnr"), Some(1));
    }

    #[test]
    fn verify_spreadsheet_exports() {
        // A byte-order mark, CRLF, a quoted header (R's write.csv), a quoted field with a
        // comma, a quote and a line break in it.
        let text = "\u{feff}\"rate\",\"name\"\r\n100,\"a, \"\"b\"\"\r\nc\"\r\n200,plain\r\n";
        let t = parse(text, "t").unwrap();
        assert_eq!(t.header, ["rate", "name"]);
        assert_eq!(cells(&t), [vec!["100", "a, \"b\"\r\nc"], vec!["200", "plain"]]);
        assert_eq!(t.rows[1].line, 4, "the quoted line break counts");
        // A last record with no line end, and an empty last field.
        let t = parse("a,b\n1,", "t").unwrap();
        assert_eq!(cells(&t), [["1", ""]]);
    }

    #[test]
    fn verify_errors_name_the_line() {
        let e = parse("a,b\n1,\"open\n2,3\n", "t").unwrap_err();
        assert!(e.contains("line 2") && e.contains("not closed"), "{e}");
        let e = parse("a,b\n\n1,\"x\"y\n", "t").unwrap_err();
        assert!(e.contains("line 3") && e.contains("closing quote"), "{e}");
        let e = parse("rate;psnr\n1;2\n", "t").unwrap_err();
        assert!(e.contains("semicolons"), "{e}");
        assert!(parse("rate\tpsnr\n1\t2\n", "t").unwrap_err().contains("tabs"));
        assert!(parse("\n# only comments\n", "t").unwrap_err().contains("empty"));
    }

    proptest::proptest! {
        /// Any fields written with [`field`] read back as they were, whatever they hold.
        #[test]
        fn written_fields_read_back(rows in proptest::collection::vec(proptest::collection::vec("\\PC{0,8}|[ ,\"#\r\n]{0,4}", 1..4), 1..5)) {
            let width = rows[0].len();
            let rows: Vec<Vec<String>> = rows.into_iter().map(|mut r| { r.resize(width, "x".into()); r }).collect();
            let header: Vec<String> = (0..width).map(|i| format!("c{i}")).collect();
            let mut text = header.join(",") + "\n";
            for r in &rows {
                text += &r.iter().map(|c| field(c)).collect::<Vec<_>>().join(",");
                text += "\r\n";
            }
            let t = parse(&text, "t").map_err(|e| proptest::test_runner::TestCaseError::fail(format!("{e}: {text:?}")))?;
            proptest::prop_assert_eq!(t.header, header);
            // A record of one empty field is a blank line, which the reader skips.
            let kept: Vec<&Vec<String>> = rows.iter().filter(|r| !(r.len() == 1 && r[0].is_empty())).collect();
            let got: Vec<&Vec<String>> = t.rows.iter().map(|r| &r.cells).collect();
            proptest::prop_assert_eq!(got, kept, "{:?}", text);
        }

        /// Any text: a table or an error, never a panic.
        #[test]
        fn any_text_parses_or_fails(text in "\\PC{0,60}|[a,\"#\r\n ]{0,40}") {
            let _ = parse(&text, "t");
        }
    }
}
