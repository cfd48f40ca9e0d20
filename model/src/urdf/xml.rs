//! A light roxmltree pass over the URDF text: what urdf-rs forgives
//! silently (a link without `<inertial>`, a joint without `<limit>`), and the
//! line and column of every link and joint and of their parts, so that each
//! complaint can point at them.

use std::collections::HashMap;
use std::path::Path;

use super::err;
use crate::error::{ModelError, TextPos};

pub(super) struct XmlFacts {
    pub links: HashMap<String, XmlLink>,
    pub joints: HashMap<String, XmlJoint>,
}

pub(super) struct XmlLink {
    pub pos: TextPos,
    pub has_inertial: bool,
    /// `<inertial><mass>` and `<inertial><inertia>`, to point at a bad value.
    pub mass_pos: Option<TextPos>,
    pub inertia_pos: Option<TextPos>,
}

pub(super) struct XmlJoint {
    pub pos: TextPos,
    pub has_limit: bool,
    pub limit_pos: Option<TextPos>,
    pub axis_pos: Option<TextPos>,
    pub dynamics_pos: Option<TextPos>,
}

/// The deepest element nesting accepted. A URDF nests four levels (robot,
/// link, visual, geometry, box); the XML parsers recurse per level, and
/// 200 000 levels overflowed the main thread's stack (measured: an abort).
pub(crate) const MAX_DEPTH: usize = 64;

/// Refuses XML nested deeper than `max` elements, at the element that goes
/// past it, by a flat scan that recurses nowhere. Comments, CDATA,
/// processing instructions, declarations and quoted attribute values are
/// skipped; the parsers judge everything else.
pub(crate) fn check_depth(file: &Path, text: &str, max: usize) -> Result<(), ModelError> {
    let b = text.as_bytes();
    let mut depth = 0usize;
    let mut i = 0;
    let skip_to = |from: usize, end: &[u8]| -> usize {
        b[from..].windows(end.len()).position(|w| w == end).map_or(b.len(), |p| from + p + end.len())
    };
    while i < b.len() {
        if b[i] != b'<' {
            i += 1;
            continue;
        }
        let rest = &b[i..];
        if rest.starts_with(b"<!--") {
            i = skip_to(i + 4, b"-->");
        } else if rest.starts_with(b"<![CDATA[") {
            i = skip_to(i + 9, b"]]>");
        } else if rest.starts_with(b"<?") {
            i = skip_to(i + 2, b"?>");
        } else if rest.starts_with(b"<!") {
            i = skip_to(i + 2, b">");
        } else if rest.starts_with(b"</") {
            depth = depth.saturating_sub(1);
            i = skip_to(i + 2, b">");
        } else {
            // A start tag: to its '>' outside quotes; "/>" closes it.
            let start = i;
            let mut j = i + 1;
            let mut quote = None;
            while j < b.len() {
                match (quote, b[j]) {
                    (None, q @ (b'"' | b'\'')) => quote = Some(q),
                    (Some(q), c) if c == q => quote = None,
                    (None, b'>') => break,
                    _ => {}
                }
                j += 1;
            }
            let empty = j > 0 && j < b.len() && b[j - 1] == b'/';
            if !empty {
                depth += 1;
                if depth > max {
                    return Err(ModelError::UrdfSyntax {
                        file: file.to_path_buf(),
                        pos: Some(TextPos::of_offset(text, start)),
                        message: format!("elements nested more than {max} deep: not a URDF (a URDF nests about four)"),
                    });
                }
            }
            i = j + 1;
        }
    }
    Ok(())
}

pub(super) fn scan(file: &Path, text: &str) -> Result<XmlFacts, ModelError> {
    let doc = roxmltree::Document::parse(text).map_err(|e| {
        let p = e.pos();
        ModelError::UrdfSyntax {
            file: file.to_path_buf(),
            pos: Some(TextPos { line: p.row as usize, column: p.col as usize }),
            message: e.to_string(),
        }
    })?;
    let pos_of = |n: roxmltree::Node| {
        let p = doc.text_pos_at(n.range().start);
        TextPos { line: p.row as usize, column: p.col as usize }
    };
    let root = doc.root_element();
    if root.tag_name().name() != "robot" {
        return Err(err(file, Some(pos_of(root)), format!("<{}>", root.tag_name().name()), "expected the root element <robot>"));
    }
    let mut links = HashMap::new();
    let mut joints = HashMap::new();
    for child in root.children().filter(|n| n.is_element()) {
        match child.tag_name().name() {
            "link" => {
                let Some(name) = child.attribute("name") else {
                    return Err(err(file, Some(pos_of(child)), "<link>", "expected a name attribute"));
                };
                let inertial = child.children().find(|n| n.has_tag_name("inertial"));
                let part = |tag: &str| inertial.and_then(|i| i.children().find(|n| n.has_tag_name(tag))).map(pos_of);
                let facts = XmlLink {
                    pos: pos_of(child),
                    has_inertial: inertial.is_some(),
                    mass_pos: part("mass"),
                    inertia_pos: part("inertia"),
                };
                if links.insert(name.to_string(), facts).is_some() {
                    return Err(err(file, Some(pos_of(child)), format!("link '{name}'"), "expected unique link names; this name is used twice"));
                }
            }
            "joint" => {
                let Some(name) = child.attribute("name") else {
                    return Err(err(file, Some(pos_of(child)), "<joint>", "expected a name attribute"));
                };
                let limit = child.children().find(|n| n.has_tag_name("limit"));
                let axis = child.children().find(|n| n.has_tag_name("axis"));
                let dynamics = child.children().find(|n| n.has_tag_name("dynamics"));
                let facts = XmlJoint {
                    pos: pos_of(child),
                    has_limit: limit.is_some(),
                    limit_pos: limit.map(pos_of),
                    axis_pos: axis.map(pos_of),
                    dynamics_pos: dynamics.map(pos_of),
                };
                if joints.insert(name.to_string(), facts).is_some() {
                    return Err(err(file, Some(pos_of(child)), format!("joint '{name}'"), "expected unique joint names; this name is used twice"));
                }
            }
            _ => {} // <material>, <transmission>, <gazebo>, ... carry nothing we need
        }
    }
    Ok(XmlFacts { links, joints })
}


/// Every link and joint urdf-rs read is one the scan found under the same
/// name. The two can differ where XML rewrites an attribute (a line break or
/// tab in a name becomes a space for the scan, not for urdf-rs); the facts
/// are then not the element's, so such a name is refused. Found by fuzzing
/// (docs/fuzzing.md): it used to panic at the first lookup.
pub(super) fn check_names(file: &Path, robot: &urdf_rs::Robot, facts: &XmlFacts) -> Result<(), ModelError> {
    let links = robot.links.iter().map(|l| ("link", l.name.as_str(), facts.links.contains_key(l.name.as_str())));
    let joints = robot.joints.iter().map(|j| ("joint", j.name.as_str(), facts.joints.contains_key(j.name.as_str())));
    for (kind, name, found) in links.chain(joints) {
        if !found {
            return Err(err(file, None, format!("{kind} '{}'", name.escape_debug()),
                "the name reads differently to the URDF parser and to the XML scan (a line break, tab or character reference in it): expected a plain name"));
        }
    }
    Ok(())
}
