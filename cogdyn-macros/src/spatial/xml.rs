//! XML for the URDF reader, through [`roxmltree`]: the document's elements as an owned tree
//! (text, comments and processing instructions dropped), each element and attribute with its
//! 1-based line for error messages, and syntax errors as a line and a reason.

use roxmltree::{Document, Error, Node, ParsingOptions};

/// An attribute and the line it is written on.
#[derive(Clone, Debug, PartialEq)]
pub struct Attr {
    pub name: String,
    pub value: String,
    pub line: usize,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Element {
    /// The name as written (`link`, `xacro:include`).
    pub name: String,
    pub attrs: Vec<Attr>,
    pub children: Vec<Element>,
    /// 1-based line of the `<` that opens the element.
    pub line: usize,
}

impl Element {
    pub fn attr(&self, name: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|a| a.name == name)
            .map(|a| a.value.as_str())
    }

    /// The line of attribute `name`, or of the element when it has none.
    pub fn attr_line(&self, name: &str) -> usize {
        self.attrs
            .iter()
            .find(|a| a.name == name)
            .map_or(self.line, |a| a.line)
    }

    pub fn child(&self, name: &str) -> Option<&Element> {
        self.children.iter().find(|c| c.name == name)
    }

    pub fn children_named<'a>(&'a self, name: &'a str) -> impl Iterator<Item = &'a Element> + 'a {
        self.children.iter().filter(move |c| c.name == name)
    }
}

/// A syntax error: line and reason.
#[derive(Debug, PartialEq)]
pub struct XmlError {
    pub line: usize,
    pub message: String,
}

/// Deepest element nesting accepted (URDF needs four levels; the limit keeps the recursive
/// conversion and drop of the tree far from the stack's end).
const MAX_DEPTH: usize = 256;

fn options<'a>() -> ParsingOptions<'a> {
    // A DOCTYPE (with entity declarations) is legal XML; roxmltree bounds entity expansion.
    ParsingOptions {
        allow_dtd: true,
        ..ParsingOptions::default()
    }
}

/// Byte offsets of the line starts, for byte offset → line.
struct Lines(Vec<usize>);

impl Lines {
    fn new(text: &str) -> Lines {
        let starts = std::iter::once(0)
            .chain(text.match_indices('\n').map(|(i, _)| i + 1))
            .collect();
        Lines(starts)
    }

    /// 1-based line of byte `pos`.
    fn line(&self, pos: usize) -> usize {
        self.0.partition_point(|&s| s <= pos).max(1)
    }

    /// Byte offset of roxmltree's position (1-based row, column in characters).
    fn offset(&self, text: &str, row: u32, col: u32) -> Option<usize> {
        let start = *self.0.get((row as usize).checked_sub(1)?)?;
        let rest = text.get(start..)?;
        let skip = (col as usize).saturating_sub(1);
        Some(
            rest.char_indices()
                .nth(skip)
                .map_or(text.len(), |(i, _)| start + i),
        )
    }
}

/// `prefix:local` as written, or `local` without a prefix (no namespace, or the default one):
/// URDF's own elements and attributes have none, so `xacro:link` is not a `link`.
fn qualified(n: Node, namespace: Option<&str>, local: &str) -> String {
    match namespace.and_then(|uri| n.lookup_prefix(uri)) {
        Some(prefix) if !prefix.is_empty() => format!("{prefix}:{local}"),
        _ => local.to_string(),
    }
}

fn convert(n: Node, lines: &Lines, depth: usize) -> Result<Element, XmlError> {
    let line = lines.line(n.range().start);
    if depth > MAX_DEPTH {
        return Err(XmlError {
            line,
            message: format!("elements are nested more than {MAX_DEPTH} levels deep"),
        });
    }
    let attrs = n
        .attributes()
        .map(|a| Attr {
            name: qualified(n, a.namespace(), a.name()),
            value: a.value().to_string(),
            line: lines.line(a.range().start),
        })
        .collect();
    let children = n
        .children()
        .filter(Node::is_element)
        .map(|c| convert(c, lines, depth + 1))
        .collect::<Result<_, _>>()?;
    Ok(Element {
        name: qualified(n, n.tag_name().namespace(), n.tag_name().name()),
        attrs,
        children,
        line,
    })
}

/// A closing tag that matches no element of a URDF (any name would do: a match only closes
/// that element first).
const PROBE_NAME: &str = "cogdyn-probe";
const PROBE: &str = "</cogdyn-probe>";

/// The name and line of the innermost element still open at byte `end`: `text[..end]` is
/// well-formed but for unclosed elements (roxmltree stopped there), so closing them one by one,
/// each as the parser names it, gives a document where that element can be looked up.
fn open_element(text: &str, end: usize) -> Option<(String, usize)> {
    let mut fixed = text.get(..end)?.to_string();
    let mut closes = 0;
    loop {
        match Document::parse_with_options(&fixed, options()) {
            Ok(doc) => {
                let e = doc
                    .descendants()
                    .rfind(|n| n.is_element() && n.range().end > end)?;
                let line = Lines::new(&fixed).line(e.range().start);
                return Some((e.tag_name().name().to_string(), line));
            }
            // Ask for the name of the innermost open element with a closing tag that does
            // not match it ...
            Err(Error::UnclosedRootNode) if closes < MAX_DEPTH => {
                fixed.push_str(PROBE);
            }
            // ... and close it.
            Err(Error::UnexpectedCloseTag(expected, actual, _))
                if actual == PROBE_NAME && fixed.ends_with(PROBE) =>
            {
                fixed.truncate(fixed.len() - PROBE.len());
                fixed.push_str(&format!("</{expected}>"));
                closes += 1;
            }
            Err(_) => return None,
        }
    }
}

fn error(text: &str, e: &Error) -> XmlError {
    let lines = Lines::new(text);
    let pos = e.pos();
    let mut line = pos.row as usize;
    let message = match e {
        Error::UnexpectedCloseTag(expected, actual, pos) => {
            let open = lines
                .offset(text, pos.row, pos.col)
                .and_then(|at| open_element(text, at));
            match open {
                Some((_, l)) => {
                    format!("closing tag </{actual}> does not match <{expected}> of line {l}")
                }
                None => format!("closing tag </{actual}> does not match <{expected}>"),
            }
        }
        Error::UnclosedRootNode => match open_element(text, text.len()) {
            Some((name, l)) => {
                line = l;
                format!("element <{name}> is never closed")
            }
            None => {
                line = lines.0.len();
                "the file ends before its elements are closed".to_string()
            }
        },
        Error::UnexpectedEndOfStream => {
            line = lines.0.len();
            "the file ends inside a tag, comment or declaration".to_string()
        }
        Error::NoRootNode => "no root element".to_string(),
        Error::DuplicatedAttribute(name, _) => format!("attribute `{name}` is written twice"),
        Error::UnknownEntityReference(name, _) => format!("unknown entity `&{name};`"),
        Error::MalformedEntityReference(_) => {
            "malformed entity reference (write `&` as `&amp;`)".to_string()
        }
        Error::InvalidAttributeValue(_) => {
            "`<` in an attribute value (write it as `&lt;`)".to_string()
        }
        Error::UnknownNamespace(prefix, _) => {
            format!("unknown namespace prefix `{prefix}` (no `xmlns:{prefix}` declaration)")
        }
        Error::InvalidName(_) => "expected a name".to_string(),
        Error::InvalidComment(_) => "a comment contains `--`".to_string(),
        Error::InvalidChar(expected, found, _) => {
            format!(
                "expected `{}`, found `{}`",
                *expected as char, *found as char
            )
        }
        Error::InvalidChar2(expected, found, _) => {
            format!("expected {expected}, found `{}`", *found as char)
        }
        Error::InvalidString(expected, _) => format!("expected `{expected}`"),
        Error::UnknownToken(_) => {
            "unexpected content (text outside the root element, or a second root element)"
                .to_string()
        }
        // The rest carry their position in roxmltree's own wording ("… at line:column").
        other => other.to_string(),
    };
    XmlError { line, message }
}

/// Parses a document and returns its root element.
pub fn parse(text: &str) -> Result<Element, XmlError> {
    let doc = Document::parse_with_options(text, options()).map_err(|e| error(text, &e))?;
    convert(doc.root_element(), &Lines::new(text), 0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_elements_attributes_and_lines() {
        let doc = "<?xml version=\"1.0\"?>\n<!-- c -->\n<robot name='r &amp; s'>\n  <link name=\"a\"/>\n  <joint name=\"j\"\n    type=\"fixed\">\n    <parent link=\"a\"/>text<![CDATA[<x>]]>\n  </joint>\n</robot>\n";
        let root = parse(doc).unwrap();
        assert_eq!(root.name, "robot");
        assert_eq!(root.attr("name"), Some("r & s"));
        assert_eq!(root.line, 3);
        assert_eq!(root.children.len(), 2);
        let joint = &root.children[1];
        assert_eq!(joint.line, 5);
        assert_eq!(joint.attr_line("type"), 6);
        assert_eq!(joint.attr_line("missing"), 5);
        assert_eq!(joint.child("parent").unwrap().attr("link"), Some("a"));
        assert_eq!(joint.child("parent").unwrap().line, 7);
    }

    #[test]
    fn accepts_doctype_bom_and_namespaces() {
        let doc = "\u{feff}<?xml version=\"1.0\"?>\n<!DOCTYPE robot>\n<robot xmlns:xacro=\"http://x\" name=\"r\">\n<xacro:link name=\"p\"/>\n<link xacro:name=\"b\" name=\"a&#x41;\"/></robot>";
        let root = parse(doc).unwrap();
        assert_eq!(root.children[0].name, "xacro:link");
        assert_eq!(root.children[1].attrs[0].name, "xacro:name");
        assert_eq!(root.children[1].attr("name"), Some("aA"));
        assert_eq!(root.children[1].line, 5);
        // A default namespace leaves the names alone.
        let root = parse("<robot xmlns=\"http://u\"><link name=\"a\"/></robot>").unwrap();
        assert_eq!(root.children[0].name, "link");
    }

    #[test]
    fn reports_mismatched_tags_with_lines() {
        let err = parse("<robot>\n<link>\n</joint>\n</robot>").unwrap_err();
        assert_eq!(err.line, 3);
        assert_eq!(
            err.message, "closing tag </joint> does not match <link> of line 2",
            "{}",
            err.message
        );
        let err = parse("<robot>\n  <a><b/>\n  <c>\n  </c><b></b>\n</robot>").unwrap_err();
        assert_eq!(
            (err.line, err.message.as_str()),
            (5, "closing tag </robot> does not match <a> of line 2")
        );
        let err = parse("<robot>\n<link name=\"a\">\n<x/>\n").unwrap_err();
        assert_eq!(
            (err.line, err.message.as_str()),
            (2, "element <link> is never closed")
        );
    }

    #[test]
    fn reports_broken_syntax_with_lines() {
        let cases: &[(&str, usize, &str)] = &[
            ("", 1, "no root element"),
            ("<!-- only a comment -->", 1, "no root element"),
            (
                "<robot>\n<link name=\"a\"",
                2,
                "the file ends before its elements are closed",
            ),
            (
                "<robot>\n<link name=\"a/>\n</robot>",
                3,
                "expected `\"`, found `<`",
            ),
            (
                "<robot>\n<link name=a/>\n</robot>",
                2,
                "expected a quote, found `a`",
            ),
            (
                "<robot>\n<link name=\"a\" name=\"b\"/>\n</robot>",
                2,
                "`name` is written twice",
            ),
            (
                "<robot>\n<link name=\"&foo;\"/>\n</robot>",
                2,
                "unknown entity `&foo;`",
            ),
            (
                "<robot>\n<link name=\"a & b\"/>\n</robot>",
                2,
                "malformed entity",
            ),
            (
                "<robot>\n<x:link/>\n</robot>",
                2,
                "unknown namespace prefix `x`",
            ),
            ("<robot>\n<!-- a -- b -->\n</robot>", 2, "`--`"),
            ("<robot/>\n<robot/>", 2, "a second root element"),
            (
                "<robot>\n</robot>\ntext",
                3,
                "text outside the root element",
            ),
            (
                "<robot>\n<link name=\"a\">\n<!-- never ends",
                3,
                "expected `-->`",
            ),
            ("<robot>\n<link name=\"a\"\x01/>\n</robot>", 2, ""),
            ("<robot>\n<li", 2, "the file ends"),
            ("<robot>\n<link name=\"a\"/>\n</robot", 3, "the file ends"),
            ("<robot>\n<![CDATA[ x", 2, ""),
        ];
        for &(doc, line, reason) in cases {
            let err = parse(doc).unwrap_err();

            assert_eq!(err.line, line, "{doc:?}: {err:?}");
            assert!(err.message.contains(reason), "{doc:?}: {err:?}");
        }
    }

    #[test]
    fn rejects_absurd_nesting_without_overflowing_the_stack() {
        let doc = format!("{}{}", "<a>".repeat(5000), "</a>".repeat(5000));
        let err = parse(&doc).unwrap_err();
        assert!(err.message.contains("nested more than"), "{err:?}");
        // An unclosed deep document: no line of the open element, but no hang either.
        let err = parse(&"<a>".repeat(5000)).unwrap_err();
        assert!(err.message.contains("ends before"), "{err:?}");
    }
}
