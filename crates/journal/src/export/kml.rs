//! KML 2.2 of a hunt's map, for Google Earth: the track, the estimate, its 95% circle, the square it
//! claimed (when it claimed one), the search area and the events. Written with quick-xml, which
//! escapes every text and attribute, so a name or an event's text holding `<`, `&` or `>` stays valid
//! XML; characters XML cannot hold at all are replaced (`xml_chars`).

use std::io;

use foxhunt_core::LatLon;
use quick_xml::Writer;
use quick_xml::events::{BytesDecl, BytesText, Event};

use super::map::HuntMap;
use super::{ExportError, Format};

/// KML 2.2's namespace (OGC 07-147r2).
pub const NAMESPACE: &str = "http://www.opengis.net/kml/2.2";

type Xml = Writer<Vec<u8>>;

/// The document as a file's bytes.
pub fn render(map: &HuntMap) -> Result<Vec<u8>, ExportError> {
    document(map).map_err(|source| ExportError::Encode { format: Format::Kml, source })
}

fn document(map: &HuntMap) -> io::Result<Vec<u8>> {
    let mut w = Writer::new_with_indent(Vec::new(), b' ', 1);
    w.write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))?;
    w.create_element("kml").with_attribute(("xmlns", NAMESPACE)).write_inner_content(|w| {
        w.create_element("Document").write_inner_content(|w| {
            text(w, "name", &map.name)?;
            text(w, "description", &map.description)?;
            // Colours are aabbggrr.
            style(w, "track", "ff0080ff", 3, None)?;
            style(w, "credible95", "ff00ffff", 2, Some("4000ffff"))?;
            style(w, "claim", "ff00ff00", 2, Some("4000ff00"))?;
            style(w, "area", "ffffffff", 1, Some("00ffffff"))?;
            placemarks(w, map)
        })?;
        Ok(())
    })?;
    let mut bytes = w.into_inner();
    bytes.push(b'\n');
    Ok(bytes)
}

fn placemarks(w: &mut Xml, map: &HuntMap) -> io::Result<()> {
    let track = map.track();
    // A LineString needs two positions.
    if track.len() >= 2 {
        placemark(w, "track", &format!("{} positions", track.len()), "track", &[], |w| {
            w.create_element("LineString").write_inner_content(|w| {
                text(w, "tessellate", "1")?;
                text(w, "coordinates", &coordinates(&track))
            })?;
            Ok(())
        })?;
    }
    for (name, e) in map.estimates() {
        let at = map.place(e.ne);
        let radius_m = map.region95_radius_m(e);
        let data = [
            ("verdict", e.verdict.clone()),
            ("located", e.located.to_string()),
            ("lat_deg", at.lat_deg.to_string()),
            ("lon_deg", at.lon_deg.to_string()),
            ("radius95_m", e.radius95_m.to_string()),
            ("max_norm", e.max_norm.to_string()),
            ("claim_side_m", e.claim_side_m.map_or_else(String::new, |m| m.to_string())),
            ("time_s", e.time_s.to_string()),
            ("sensor", map.sensor.clone()),
        ];
        let description = format!("{}: {at}, 95% within {radius_m:.1} m", e.verdict);
        placemark(w, name, &description, "credible95", &data, |w| point(w, at))?;
        placemark(w, "95% credible circle", &format!("radius {radius_m:.1} m"), "credible95", &[], |w| {
            polygon(w, &map.region95_ring(e))
        })?;
        if let (Some(side_m), Some(ring)) = (e.claim_side_m, map.claim_ring(e)) {
            let description = format!("{side_m:.1} m on a side, holding {:.2} of the belief", e.max_norm);
            placemark(w, "claimed square", &description, "claim", &[], |w| polygon(w, &ring))?;
        }
    }
    placemark(w, "search area", "", "area", &[], |w| polygon(w, &map.area_ring()))?;
    if !map.events.is_empty() {
        w.create_element("Folder").write_inner_content(|w| {
            text(w, "name", "events")?;
            for event in &map.events {
                let data = [("t_s", event.t_s.to_string())];
                placemark(w, &event.kind, &event.text, "", &data, |w| point(w, map.place(event.ne)))?;
            }
            Ok(())
        })?;
    }
    Ok(())
}

fn text(w: &mut Xml, tag: &str, content: &str) -> io::Result<()> {
    w.create_element(tag).write_text_content(BytesText::new(&xml_chars(content)))?;
    Ok(())
}

/// `text` with every character XML 1.0 cannot hold, escaped or not (control characters other than
/// tab and newlines, U+FFFE, U+FFFF), replaced by U+FFFD: an autopilot's status text padded with NULs
/// must not make the file unreadable.
pub fn xml_chars(text: &str) -> std::borrow::Cow<'_, str> {
    let allowed = |c: char| matches!(c, '\t' | '\n' | '\r' | '\u{20}'..='\u{fffd}' | '\u{10000}'..);
    if text.chars().all(allowed) {
        return text.into();
    }
    text.chars().map(|c| if allowed(c) { c } else { char::REPLACEMENT_CHARACTER }).collect::<String>().into()
}

/// `lon,lat,alt` tuples, KML's order; eight decimals are about a millimetre.
fn coordinates(points: &[LatLon]) -> String {
    let tuples: Vec<String> = points.iter().map(|p| format!("{:.8},{:.8},0", p.lon_deg, p.lat_deg)).collect();
    tuples.join(" ")
}

fn style(w: &mut Xml, id: &str, line_colour: &str, width: u32, fill_colour: Option<&str>) -> io::Result<()> {
    w.create_element("Style").with_attribute(("id", id)).write_inner_content(|w| {
        w.create_element("LineStyle").write_inner_content(|w| {
            text(w, "color", line_colour)?;
            text(w, "width", &width.to_string())
        })?;
        if let Some(fill) = fill_colour {
            w.create_element("PolyStyle").write_inner_content(|w| text(w, "color", fill))?;
        }
        Ok(())
    })?;
    Ok(())
}

/// A Placemark: its name, description and style (each left out when empty), its data, then the geometry `geometry` writes (KML
/// fixes that order).
fn placemark(
    w: &mut Xml,
    name: &str,
    description: &str,
    style: &str,
    data: &[(&str, String)],
    geometry: impl FnOnce(&mut Xml) -> io::Result<()>,
) -> io::Result<()> {
    w.create_element("Placemark").write_inner_content(|w| {
        text(w, "name", name)?;
        if !description.is_empty() {
            text(w, "description", description)?;
        }
        if !style.is_empty() {
            text(w, "styleUrl", &format!("#{style}"))?;
        }
        if !data.is_empty() {
            w.create_element("ExtendedData").write_inner_content(|w| {
                for (key, value) in data {
                    w.create_element("Data")
                        .with_attribute(("name", *key))
                        .write_inner_content(|w| text(w, "value", value))?;
                }
                Ok(())
            })?;
        }
        geometry(w)
    })?;
    Ok(())
}

fn point(w: &mut Xml, at: LatLon) -> io::Result<()> {
    w.create_element("Point").write_inner_content(|w| text(w, "coordinates", &coordinates(&[at])))?;
    Ok(())
}

fn polygon(w: &mut Xml, ring: &[LatLon]) -> io::Result<()> {
    w.create_element("Polygon").write_inner_content(|w| {
        w.create_element("outerBoundaryIs").write_inner_content(|w| {
            w.create_element("LinearRing")
                .write_inner_content(|w| text(w, "coordinates", &coordinates(ring)))?;
            Ok(())
        })?;
        Ok(())
    })?;
    Ok(())
}
