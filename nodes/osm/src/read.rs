//! Reading the road ways of an OSM extract: `.osm.pbf` through `osmpbf`, `.osm` XML through `quick-xml`,
//! `.osm.bz2` through `bzip2`. Only ways tagged `highway=*` that ground traffic uses are kept, with the
//! coordinates of the nodes they reference.

use std::collections::{HashMap, HashSet};
use std::io::{BufRead, BufReader, Read};
use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum OsmError {
    // The cause is in the message and not also the error's source (anyhow's `{:#}` would name it twice).
    #[error("cannot read {path}: {cause}")]
    Io { path: String, cause: std::io::Error },
    #[error("{path} is empty")]
    Empty { path: String },
    #[error("{path} is not a valid OSM PBF file: {message}")]
    Pbf { path: String, message: String },
    #[error("{path} is not valid OSM XML (byte {position}): {message}")]
    Xml { path: String, position: u64, message: String },
    #[error("{path} holds no road ways (no `highway` way that ground traffic uses)")]
    NoRoads { path: String },
    #[error("{0}")]
    Window(String),
}

/// Which `highway=*` ways count as roads for ground users and targets.
#[derive(Debug, Clone)]
pub struct RoadFilter {
    /// `highway` values that are not usable ground ways (planned, closed, not a way at all).
    pub excluded: Vec<String>,
}

impl Default for RoadFilter {
    fn default() -> Self {
        // Everything people or vehicles move along counts (the paper's densities, up to 72.6 km/km², only
        // come out with footways and service roads included); what is not built, not open, or not a line
        // one travels along is left out.
        let excluded = [
            "proposed",
            "construction",
            "abandoned",
            "disused",
            "razed",
            "planned",
            "platform",
            "bus_stop",
            "elevator",
            "emergency_bay",
            "rest_area",
            "services",
            "raceway",
            "escape",
            "no",
            "none",
        ];
        RoadFilter { excluded: excluded.iter().map(|s| s.to_string()).collect() }
    }
}

impl RoadFilter {
    /// Whether a way with these tags is a road; `area=yes` (a square drawn as a closed way) is not.
    pub fn keeps<'a>(&self, tags: impl Iterator<Item = (&'a str, &'a str)>) -> Option<String> {
        let mut highway = None;
        for (key, value) in tags {
            match key {
                "highway" => highway = Some(value),
                "area" if value == "yes" => return None,
                "access" if value == "no" => return None,
                _ => {}
            }
        }
        highway.filter(|h| !self.excluded.iter().any(|e| e == h)).map(str::to_owned)
    }
}

/// One kept way: its id, `highway` value and node references in order.
#[derive(Debug, Clone, PartialEq)]
pub struct OsmWay {
    pub id: i64,
    pub highway: String,
    pub refs: Vec<i64>,
}

/// The road ways of an extract and the (lat, lon) of every node they reference that the file holds.
#[derive(Debug, Clone, Default)]
pub struct OsmData {
    pub ways: Vec<OsmWay>,
    /// node id → [lat, lon] in degrees.
    pub nodes: HashMap<i64, [f64; 2]>,
    /// References to nodes the file does not hold (ways clipped by the extract's boundary).
    pub missing_refs: usize,
    /// [min_lat, min_lon, max_lat, max_lon] of the file's header when it has one, else of its road nodes.
    pub bounds: [f64; 4],
}

impl OsmData {
    /// Total length of the kept ways in metres (haversine per segment, segments with a missing node skipped).
    pub fn road_length_m(&self) -> f64 {
        self.segments().map(|(a, b)| crate::haversine_m(a, b)).sum()
    }

    /// Every segment of every kept way whose two nodes the file holds, as (lat, lon) pairs.
    pub fn segments(&self) -> impl Iterator<Item = ([f64; 2], [f64; 2])> + '_ {
        self.ways.iter().flat_map(move |w| {
            w.refs.windows(2).filter_map(move |pair| Some((*self.nodes.get(&pair[0])?, *self.nodes.get(&pair[1])?)))
        })
    }

    /// Distinct nodes the kept ways reference (held by the file).
    pub fn road_node_count(&self) -> usize {
        self.nodes.len()
    }

    fn finish(mut self, path: &str, header_bounds: Option<[f64; 4]>) -> Result<OsmData, OsmError> {
        if self.ways.is_empty() {
            return Err(OsmError::NoRoads { path: path.into() });
        }
        let needed: HashSet<i64> = self.ways.iter().flat_map(|w| w.refs.iter().copied()).collect();
        self.nodes.retain(|id, _| needed.contains(id));
        self.missing_refs = self.ways.iter().flat_map(|w| &w.refs).filter(|id| !self.nodes.contains_key(id)).count();
        if self.nodes.is_empty() {
            return Err(OsmError::NoRoads { path: path.into() });
        }
        self.bounds = header_bounds.unwrap_or_else(|| {
            let mut b = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
            for p in self.nodes.values() {
                b = [b[0].min(p[0]), b[1].min(p[1]), b[2].max(p[0]), b[3].max(p[1])];
            }
            b
        });
        Ok(self)
    }
}

/// Reads the road ways of `path`: `.pbf` by its PBF structure, anything else as OSM XML, bz2-compressed
/// when it starts with the bzip2 magic.
pub fn read(path: &Path, filter: &RoadFilter) -> Result<OsmData, OsmError> {
    let shown = path.display().to_string();
    let io = |cause| OsmError::Io { path: shown.clone(), cause };
    let mut file = std::fs::File::open(path).map_err(io)?;
    let mut magic = [0u8; 3];
    let got = file.read(&mut magic).map_err(io)?;
    if got == 0 {
        return Err(OsmError::Empty { path: shown });
    }
    drop(file);
    let name = path.file_name().map(|n| n.to_string_lossy().to_lowercase()).unwrap_or_default();
    if name.ends_with(".pbf") {
        return read_pbf(path, &shown, filter);
    }
    let file = std::fs::File::open(path).map_err(io)?;
    if &magic[..got] == b"BZh" {
        read_xml(BufReader::new(bzip2::read::MultiBzDecoder::new(file)), &shown, filter)
    } else {
        read_xml(BufReader::new(file), &shown, filter)
    }
}

fn read_pbf(path: &Path, shown: &str, filter: &RoadFilter) -> Result<OsmData, OsmError> {
    let pbf = |e: osmpbf::Error| OsmError::Pbf { path: shown.into(), message: e.to_string() };
    // Two passes keep memory to the road nodes: ways first, then the coordinates of what they reference.
    let mut data = OsmData::default();
    osmpbf::ElementReader::from_path(path)
        .map_err(pbf)?
        .for_each(|element| {
            if let osmpbf::Element::Way(way) = element {
                if let Some(highway) = filter.keeps(way.tags()) {
                    data.ways.push(OsmWay { id: way.id(), highway, refs: way.refs().collect() });
                }
            }
        })
        .map_err(pbf)?;
    if data.ways.is_empty() {
        return Err(OsmError::NoRoads { path: shown.into() });
    }
    let needed: HashSet<i64> = data.ways.iter().flat_map(|w| w.refs.iter().copied()).collect();
    osmpbf::ElementReader::from_path(path)
        .map_err(pbf)?
        .for_each(|element| {
            let (id, lat, lon) = match element {
                osmpbf::Element::Node(n) => (n.id(), n.lat(), n.lon()),
                osmpbf::Element::DenseNode(n) => (n.id(), n.lat(), n.lon()),
                _ => return,
            };
            if needed.contains(&id) {
                data.nodes.insert(id, [lat, lon]);
            }
        })
        .map_err(pbf)?;
    let header = pbf_header_bounds(path, shown)?;
    data.finish(shown, header)
}

/// The bounding box in a PBF header block, when the file has one.
fn pbf_header_bounds(path: &Path, shown: &str) -> Result<Option<[f64; 4]>, OsmError> {
    let pbf = |e: osmpbf::Error| OsmError::Pbf { path: shown.into(), message: e.to_string() };
    let reader = osmpbf::BlobReader::from_path(path).map_err(pbf)?;
    for blob in reader {
        let blob = blob.map_err(pbf)?;
        if let osmpbf::BlobDecode::OsmHeader(header) = blob.decode().map_err(pbf)? {
            return Ok(header.bbox().map(|b| [b.bottom, b.left, b.top, b.right]));
        }
    }
    Ok(None)
}

fn read_xml<R: BufRead>(reader: R, shown: &str, filter: &RoadFilter) -> Result<OsmData, OsmError> {
    use quick_xml::events::Event;
    let mut xml = quick_xml::Reader::from_reader(reader);
    let mut buf = Vec::new();
    let mut data = OsmData::default();
    let mut header_bounds = None;
    let mut saw_osm = false;
    // The way being read: id, node refs, tags.
    type OpenWay = (i64, Vec<i64>, Vec<(String, String)>);
    let mut way: Option<OpenWay> = None;
    loop {
        let position = xml.buffer_position();
        let fail = |message: String| OsmError::Xml { path: shown.into(), position, message };
        let event = xml.read_event_into(&mut buf).map_err(|e| fail(e.to_string()))?;
        match event {
            Event::Start(ref e) | Event::Empty(ref e) => {
                let empty = matches!(event, Event::Empty(_));
                let attrs = attributes(e).map_err(fail)?;
                let get = |key: &str| attrs.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str());
                let number = |key: &str| -> Result<f64, OsmError> {
                    let value = get(key).ok_or_else(|| {
                        fail(format!("<{}> without `{key}`", String::from_utf8_lossy(e.name().as_ref())))
                    })?;
                    value.parse::<f64>().map_err(|_| fail(format!("`{key}` is not a number: {value:?}")))
                };
                let integer = |key: &str| -> Result<i64, OsmError> {
                    let value = get(key).ok_or_else(|| {
                        fail(format!("<{}> without `{key}`", String::from_utf8_lossy(e.name().as_ref())))
                    })?;
                    value.parse::<i64>().map_err(|_| fail(format!("`{key}` is not an integer id: {value:?}")))
                };
                match e.name().as_ref() {
                    b"osm" => saw_osm = true,
                    b"bounds" => {
                        header_bounds =
                            Some([number("minlat")?, number("minlon")?, number("maxlat")?, number("maxlon")?]);
                    }
                    b"node" => {
                        let (lat, lon) = (number("lat")?, number("lon")?);
                        if !(-90.0..=90.0).contains(&lat) || !(-180.0..=180.0).contains(&lon) {
                            return Err(fail(format!("node coordinates out of range: lat {lat}, lon {lon}")));
                        }
                        data.nodes.insert(integer("id")?, [lat, lon]);
                    }
                    b"way" => {
                        let id = integer("id")?;
                        if empty {
                            continue;
                        }
                        way = Some((id, Vec::new(), Vec::new()));
                    }
                    b"nd" => {
                        if let Some((_, refs, _)) = way.as_mut() {
                            refs.push(integer("ref")?);
                        }
                    }
                    b"tag" => {
                        if let (Some((_, _, tags)), Some(k), Some(v)) = (way.as_mut(), get("k"), get("v")) {
                            tags.push((k.to_owned(), v.to_owned()));
                        }
                    }
                    _ => {}
                }
            }
            Event::End(ref e) if e.name().as_ref() == b"way" => {
                if let Some((id, refs, tags)) = way.take() {
                    if let Some(highway) = filter.keeps(tags.iter().map(|(k, v)| (k.as_str(), v.as_str()))) {
                        data.ways.push(OsmWay { id, highway, refs });
                    }
                }
            }
            Event::Eof => break,
            _ => {}
        }
        buf.clear();
    }
    if !saw_osm {
        return Err(OsmError::Xml { path: shown.into(), position: 0, message: "no <osm> root element".into() });
    }
    data.finish(shown, header_bounds)
}

fn attributes(e: &quick_xml::events::BytesStart) -> Result<Vec<(String, String)>, String> {
    e.attributes()
        .map(|a| {
            let a = a.map_err(|err| err.to_string())?;
            let value = a.unescape_value().map_err(|err| err.to_string())?;
            Ok((String::from_utf8_lossy(a.key.as_ref()).into_owned(), value.into_owned()))
        })
        .collect()
}
