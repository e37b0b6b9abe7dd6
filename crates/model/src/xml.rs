//! Parsing XML for the URDF and SDFormat readers: a nesting-depth limit checked before
//! roxmltree sees the text, and line numbers of nodes in O(log n) each.
//!
//! roxmltree's parser is recursive (one `parse_element` ↔ `parse_content` pair of stack frames
//! per level, about 650 bytes): a file nested some ten thousand levels deep overflowed the
//! stack and aborted the process. [`parse`] first measures the depth in one linear scan and
//! refuses a file nested deeper than [`MAX_XML_DEPTH`] (robot files are 3 to 10 levels deep)
//! as a [`ModelError::Xml`]. roxmltree refuses DTDs by default, so no entity can add depth.
//!
//! `Document::text_pos_at` scans the text from its start on every call: calling it for every
//! element made loading cost elements × file size. [`Lines`] indexes the line starts once.

use crate::ModelError;
use roxmltree::{Document, Node};

/// The deepest element nesting the readers accept (the root element is level 1). At 1000
/// levels roxmltree needs about 0.7 MB of stack, well within a 2 MB thread stack.
pub const MAX_XML_DEPTH: usize = 1000;

/// Parses XML text after checking its nesting depth; errors name `file`.
pub(crate) fn parse<'i>(text: &'i str, file: &str) -> Result<Document<'i>, ModelError> {
    if let Some(line) = too_deep(text, MAX_XML_DEPTH) {
        return Err(ModelError::Xml {
            file: file.to_string(),
            message: format!(
                "elements are nested more than {MAX_XML_DEPTH} levels deep (at line {line}); \
                 robot files are a few levels deep"
            ),
        });
    }
    Document::parse(text).map_err(|e| ModelError::Xml {
        file: file.to_string(),
        message: e.to_string(),
    })
}

/// The 1-based line where the element nesting of `text` first exceeds `max`, if it does.
///
/// An upper bound of the depth roxmltree's recursion reaches: every `<name` opens a level
/// unless its tag ends with `/>`, every `</` closes one; comments, CDATA sections, processing
/// instructions and quoted attribute values are skipped. Malformed text is left to roxmltree.
fn too_deep(text: &str, max: usize) -> Option<usize> {
    let b = text.as_bytes();
    let find = |from: usize, pat: &[u8]| -> usize {
        b[from.min(b.len())..]
            .windows(pat.len())
            .position(|w| w == pat)
            .map_or(b.len(), |p| from + p + pat.len())
    };
    let (mut i, mut depth) = (0usize, 0usize);
    while i < b.len() {
        if b[i] != b'<' {
            i += 1;
            continue;
        }
        let rest = &b[i..];
        if rest.starts_with(b"<!--") {
            i = find(i + 4, b"-->");
        } else if rest.starts_with(b"<![CDATA[") {
            i = find(i + 9, b"]]>");
        } else if rest.starts_with(b"<?") {
            i = find(i + 2, b"?>");
        } else if rest.starts_with(b"</") {
            depth = depth.saturating_sub(1);
            i += 2;
        } else if rest.starts_with(b"<!") {
            i += 2;
        } else {
            // A start tag: find its end outside quoted attribute values.
            let mut k = i + 1;
            let mut quote = None;
            while k < b.len() {
                match (quote, b[k]) {
                    (None, b'"' | b'\'') => quote = Some(b[k]),
                    (Some(q), c) if c == q => quote = None,
                    (None, b'>') => break,
                    _ => {}
                }
                k += 1;
            }
            if !(k < b.len() && b[k - 1] == b'/') {
                depth += 1;
                if depth > max {
                    return Some(1 + b[..i].iter().filter(|&&c| c == b'\n').count());
                }
            }
            i = k + 1;
        }
    }
    None
}

/// Byte offsets of the line starts of a text, for 1-based line numbers by binary search.
pub(crate) struct Lines {
    starts: Vec<usize>,
}

impl Lines {
    /// Indexes `text` (one pass).
    pub fn new(text: &str) -> Lines {
        let mut starts = vec![0];
        starts.extend(
            text.bytes()
                .enumerate()
                .filter(|(_, c)| *c == b'\n')
                .map(|(k, _)| k + 1),
        );
        Lines { starts }
    }

    /// The 1-based line of byte offset `pos`.
    pub fn line_of(&self, pos: usize) -> u32 {
        let line = self.starts.partition_point(|&s| s <= pos);
        u32::try_from(line).unwrap_or(u32::MAX)
    }

    /// The 1-based line where node `n` starts.
    pub fn line(&self, n: Node) -> u32 {
        self.line_of(n.range().start)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn nested(depth: usize, leaf: &str) -> String {
        format!("{}{leaf}{}", "<a>".repeat(depth), "</a>".repeat(depth))
    }

    #[test]
    fn depth_limit() {
        assert_eq!(too_deep(&nested(MAX_XML_DEPTH, ""), MAX_XML_DEPTH), None);
        assert_eq!(
            too_deep(&nested(MAX_XML_DEPTH + 1, ""), MAX_XML_DEPTH),
            Some(1)
        );
        // Self-closing tags, closed siblings, comments, CDATA and quoted '>' add no depth.
        let flat =
            "<r a='x>y' b=\"/>\"><!-- <a><a> --><![CDATA[<a><a>]]><?pi <a> ?><e/><e></e></r>";
        assert_eq!(too_deep(flat, 2), None);
        assert_eq!(too_deep(flat, 1), Some(1));
        assert_eq!(too_deep("<r>\n<a>\n<b>", 2), Some(3));
        // Far deeper than the limit: an error, not a stack overflow.
        let deep = nested(100_000, "");
        let e = parse(&deep, "deep.urdf").unwrap_err().to_string();
        assert!(
            e.starts_with("deep.urdf: malformed XML: elements are nested more than 1000"),
            "{e}"
        );
        assert!(parse(&nested(MAX_XML_DEPTH, ""), "ok.urdf").is_ok());
    }

    #[test]
    fn lines() {
        let text = "<a>\n<b/>\r\n\n<c/></a>";
        let doc = Document::parse(text).unwrap();
        let lines = Lines::new(text);
        for n in doc.descendants() {
            assert_eq!(lines.line(n), doc.text_pos_at(n.range().start).row, "{n:?}");
        }
        assert_eq!(lines.line_of(text.len()), 4);
    }
}
