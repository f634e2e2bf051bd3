//! Readers of the files `export` writes, written from the formats' descriptions, not from
//! dexmap's writers.

/// A PLY reader written from the format's description (header of `property <type> <name>` lines,
/// then binary little-endian records), not from dexmap's writer: the named properties of every
/// vertex as f64.
pub fn ply_vertices(bytes: &[u8]) -> (Vec<String>, Vec<Vec<f64>>) {
    let end = bytes
        .windows(11)
        .position(|w| w == b"end_header\n")
        .unwrap()
        + 11;
    let header = std::str::from_utf8(&bytes[..end]).unwrap();
    assert!(header.starts_with("ply\nformat binary_little_endian 1.0\n"));
    let n: usize = header
        .lines()
        .find_map(|l| l.strip_prefix("element vertex "))
        .unwrap()
        .parse()
        .unwrap();
    let props: Vec<(String, String)> = header
        .lines()
        .filter_map(|l| l.strip_prefix("property "))
        .map(|l| {
            let (t, name) = l.split_once(' ').unwrap();
            (t.to_string(), name.to_string())
        })
        .collect();
    let size = |t: &str| match t {
        "float" => 4,
        "uchar" => 1,
        other => panic!("unexpected PLY type {other}"),
    };
    let record: usize = props.iter().map(|(t, _)| size(t)).sum();
    let body = &bytes[end..];
    assert_eq!(body.len(), n * record, "{record} bytes a vertex");
    let rows = body
        .chunks_exact(record)
        .map(|c| {
            let mut at = 0;
            props
                .iter()
                .map(|(t, _)| {
                    let v = match t.as_str() {
                        "float" => f64::from(f32::from_le_bytes(c[at..at + 4].try_into().unwrap())),
                        _ => f64::from(c[at]),
                    };
                    at += size(t);
                    v
                })
                .collect()
        })
        .collect();
    (props.into_iter().map(|p| p.1).collect(), rows)
}

/// A VTK XML ImageData reader written from the VTK file-format description (WholeExtent counts
/// points, cells are one fewer per axis; appended raw data after '_', each array at its offset as
/// a UInt64 byte count and the values, or, with `compressor="vtkZLibDataCompressor"`, a UInt64
/// header [blocks, block size, last block's size when partial (0 when full), each block's
/// compressed size] and the zlib blocks; field data as ascii), not from dexmap's writer.
pub struct ImageData {
    pub points: [usize; 3],
    pub origin: [f64; 3],
    pub spacing: [f64; 3],
    pub cell_arrays: Vec<(String, Vec<f64>)>,
    /// Whether the appended data was zlib-compressed.
    pub compressed: bool,
    /// The compressed arrays' block headers, in the order of `cell_arrays`.
    pub block_headers: Vec<Vec<u64>>,
    /// Field data: numbers (Float64 and the like, ascii) ...
    pub field_numbers: Vec<(String, Vec<f64>)>,
    /// ... and strings (ascii String arrays: each string's bytes as numbers, then 0).
    pub field_strings: Vec<(String, Vec<String>)>,
}

impl ImageData {
    pub fn cells(&self, name: &str) -> &[f64] {
        &self.cell_arrays.iter().find(|a| a.0 == name).unwrap().1
    }
    pub fn number(&self, name: &str) -> f64 {
        let v = &self.field_numbers.iter().find(|a| a.0 == name).unwrap().1;
        assert_eq!(v.len(), 1, "{name}");
        v[0]
    }
    pub fn strings(&self, name: &str) -> &[String] {
        &self.field_strings.iter().find(|a| a.0 == name).unwrap().1
    }
}

/// The attribute `k` of an XML element's text.
fn attribute<'a>(decl: &'a str, k: &str) -> Option<&'a str> {
    let at = decl.find(&format!(" {k}=\""))? + k.len() + 3;
    Some(&decl[at..at + decl[at..].find('"')?])
}

/// One array's bytes from the appended data at `at`: raw (a UInt64 count, then the bytes) or
/// zlib-compressed (the block header, then the blocks), with the header when compressed.
fn appended(data: &[u8], at: usize, compressed: bool) -> (Vec<u8>, Vec<u64>) {
    let word = |i: usize| u64::from_le_bytes(data[at + 8 * i..at + 8 * i + 8].try_into().unwrap());
    if !compressed {
        let count = word(0) as usize;
        return (data[at + 8..at + 8 + count].to_vec(), Vec::new());
    }
    let (blocks, block_size, last) = (word(0) as usize, word(1) as usize, word(2) as usize);
    let header: Vec<u64> = (0..3 + blocks).map(word).collect();
    let mut from = at + 8 * (3 + blocks);
    let mut out = Vec::new();
    for b in 0..blocks {
        let size = header[3 + b] as usize;
        let mut block = Vec::new();
        std::io::Read::read_to_end(
            &mut flate2::read::ZlibDecoder::new(&data[from..from + size]),
            &mut block,
        )
        .unwrap();
        let expected = if b + 1 == blocks && last != 0 {
            last
        } else {
            block_size
        };
        assert_eq!(block.len(), expected, "block {b} of {blocks}");
        out.extend(block);
        from += size;
    }
    (out, header)
}

pub fn read_vti(bytes: &[u8]) -> ImageData {
    let marker = bytes.windows(8).position(|w| w == b"encoding").unwrap();
    let underscore = marker + bytes[marker..].iter().position(|&b| b == b'_').unwrap();
    let xml = std::str::from_utf8(&bytes[..underscore]).unwrap();
    assert!(xml.contains("type=\"ImageData\"") && xml.contains("byte_order=\"LittleEndian\""));
    assert!(xml.contains("header_type=\"UInt64\""));
    let root = &xml[xml.find("<VTKFile").unwrap()..];
    let root = &root[..root.find('>').unwrap()];
    let compressed = match attribute(root, "compressor") {
        None => false,
        Some("vtkZLibDataCompressor") => true,
        Some(c) => panic!("unexpected compressor {c}"),
    };
    let attr = |name: &str| -> Vec<f64> {
        attribute(xml, name)
            .unwrap()
            .split_whitespace()
            .map(|v| v.parse().unwrap())
            .collect()
    };
    let extent = attr("WholeExtent");
    let points = [0, 1, 2].map(|k| (extent[2 * k + 1] - extent[2 * k]) as usize + 1);
    let cells: usize = points.iter().map(|p| p - 1).product();
    let data = &bytes[underscore + 1..];
    let cell_xml = &xml[xml.find("<CellData").unwrap()..xml.find("</CellData>").unwrap()];
    let (mut cell_arrays, mut block_headers) = (Vec::new(), Vec::new());
    for decl in cell_xml.split("<DataArray").skip(1) {
        let field = |k: &str| attribute(decl, k).unwrap().to_string();
        assert_eq!(field("format"), "appended");
        let offset: usize = field("offset").parse().unwrap();
        let (raw, header) = appended(data, offset, compressed);
        let values: Vec<f64> = match field("type").as_str() {
            "Float32" => raw
                .chunks_exact(4)
                .map(|c| f64::from(f32::from_le_bytes(c.try_into().unwrap())))
                .collect(),
            "UInt8" => raw.iter().map(|&b| f64::from(b)).collect(),
            t => panic!("unexpected type {t}"),
        };
        assert_eq!(values.len(), cells, "{}", field("Name"));
        cell_arrays.push((field("Name"), values));
        block_headers.push(header);
    }
    let (field_numbers, field_strings) = field_data(xml);
    let o = attr("Origin");
    let sp = attr("Spacing");
    ImageData {
        points,
        origin: [o[0], o[1], o[2]],
        spacing: [sp[0], sp[1], sp[2]],
        cell_arrays,
        compressed,
        block_headers,
        field_numbers,
        field_strings,
    }
}

/// Field data (ascii `<DataArray>` numbers and `<Array type="String">` strings, each string's
/// bytes as numbers then 0) of a VTK XML file's text.
#[allow(clippy::type_complexity)]
fn field_data(xml: &str) -> (Vec<(String, Vec<f64>)>, Vec<(String, Vec<String>)>) {
    let (mut field_numbers, mut field_strings) = (Vec::new(), Vec::new());
    if let (Some(a), Some(b)) = (xml.find("<FieldData>"), xml.find("</FieldData>")) {
        // Each element: <DataArray ...>text</DataArray> or <Array ...>text</Array>.
        let mut rest = &xml[a + "<FieldData>".len()..b];
        while let Some(open) = rest.find('<') {
            let close = open + rest[open..].find('>').unwrap();
            let decl = &rest[open..close];
            let end = close + rest[close..].find("</").unwrap();
            let text = &rest[close + 1..end];
            rest = &rest[end + rest[end..].find('>').unwrap() + 1..];
            assert_eq!(attribute(decl, "format"), Some("ascii"), "{decl}");
            let name = attribute(decl, "Name").unwrap().to_string();
            let tuples: usize = attribute(decl, "NumberOfTuples").unwrap().parse().unwrap();
            if attribute(decl, "type") == Some("String") {
                let codes: Vec<u8> = text
                    .split_whitespace()
                    .map(|c| c.parse().unwrap())
                    .collect();
                assert_eq!(codes.last(), Some(&0), "{name}: each string ends in 0");
                let strings: Vec<String> = codes[..codes.len() - 1]
                    .split(|&c| c == 0)
                    .map(|s| String::from_utf8(s.to_vec()).unwrap())
                    .collect();
                assert_eq!(strings.len(), tuples, "{name}");
                field_strings.push((name, strings));
            } else {
                let values: Vec<f64> = text
                    .split_whitespace()
                    .map(|v| v.parse().unwrap())
                    .collect();
                assert_eq!(values.len(), tuples, "{name}");
                field_numbers.push((name, values));
            }
        }
    }
    (field_numbers, field_strings)
}

/// Values of a little-endian array of VTK type `vtk_type` as f64.
fn values_of(vtk_type: &str, raw: &[u8]) -> Vec<f64> {
    match vtk_type {
        "Float32" => raw
            .chunks_exact(4)
            .map(|c| f64::from(f32::from_le_bytes(c.try_into().unwrap())))
            .collect(),
        "Int64" => raw
            .chunks_exact(8)
            .map(|c| i64::from_le_bytes(c.try_into().unwrap()) as f64)
            .collect(),
        "UInt8" => raw.iter().map(|&b| f64::from(b)).collect(),
        t => panic!("unexpected type {t}"),
    }
}

/// A VTK XML PolyData file, read as [`read_vti`] reads ImageData (appended raw data, zlib blocks
/// or not, ascii field data): its points, point arrays and vertex cells.
pub struct PolyData {
    pub points: Vec<[f64; 3]>,
    pub point_arrays: Vec<(String, Vec<f64>)>,
    /// The Verts cells: connectivity and offsets (each cell's end in connectivity).
    pub connectivity: Vec<f64>,
    pub offsets: Vec<f64>,
    /// The Piece's declared counts: NumberOfPoints, NumberOfVerts, and the other cells'
    /// (lines, strips, polys) added up.
    pub declared: [usize; 3],
    pub compressed: bool,
    pub field_numbers: Vec<(String, Vec<f64>)>,
    pub field_strings: Vec<(String, Vec<String>)>,
}

impl PolyData {
    pub fn array(&self, name: &str) -> &[f64] {
        &self.point_arrays.iter().find(|a| a.0 == name).unwrap().1
    }
    pub fn number(&self, name: &str) -> f64 {
        let v = &self.field_numbers.iter().find(|a| a.0 == name).unwrap().1;
        assert_eq!(v.len(), 1, "{name}");
        v[0]
    }
    pub fn strings(&self, name: &str) -> &[String] {
        &self.field_strings.iter().find(|a| a.0 == name).unwrap().1
    }
}

pub fn read_vtp(bytes: &[u8]) -> PolyData {
    let marker = bytes.windows(8).position(|w| w == b"encoding").unwrap();
    let underscore = marker + bytes[marker..].iter().position(|&b| b == b'_').unwrap();
    let xml = std::str::from_utf8(&bytes[..underscore]).unwrap();
    assert!(xml.contains("type=\"PolyData\"") && xml.contains("byte_order=\"LittleEndian\""));
    assert!(xml.contains("header_type=\"UInt64\""));
    let root = &xml[xml.find("<VTKFile").unwrap()..];
    let root = &root[..root.find('>').unwrap()];
    let compressed = match attribute(root, "compressor") {
        None => false,
        Some("vtkZLibDataCompressor") => true,
        Some(c) => panic!("unexpected compressor {c}"),
    };
    let piece = &xml[xml.find("<Piece").unwrap()..];
    let piece_decl = &piece[..piece.find('>').unwrap()];
    let count = |k: &str| -> usize { attribute(piece_decl, k).unwrap().parse().unwrap() };
    let declared = [
        count("NumberOfPoints"),
        count("NumberOfVerts"),
        count("NumberOfLines") + count("NumberOfStrips") + count("NumberOfPolys"),
    ];
    let data = &bytes[underscore + 1..];
    let section = |tag: &str| -> Vec<(String, Vec<f64>, usize)> {
        let open = format!("<{tag}");
        let Some(a) = xml.find(&open) else {
            return Vec::new();
        };
        let b = xml.find(&format!("</{tag}>")).unwrap();
        xml[a..b]
            .split("<DataArray")
            .skip(1)
            .map(|decl| {
                let field = |k: &str| attribute(decl, k).unwrap().to_string();
                assert_eq!(field("format"), "appended");
                let (raw, _) = appended(data, field("offset").parse().unwrap(), compressed);
                let components =
                    attribute(decl, "NumberOfComponents").map_or(1, |c| c.parse().unwrap());
                (
                    attribute(decl, "Name").unwrap_or("").to_string(),
                    values_of(&field("type"), &raw),
                    components,
                )
            })
            .collect()
    };
    let points = section("Points");
    assert_eq!(points.len(), 1, "one Points array");
    assert_eq!(points[0].2, 3, "three components");
    let points: Vec<[f64; 3]> = points[0]
        .1
        .chunks_exact(3)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    assert_eq!(points.len(), declared[0]);
    let point_arrays: Vec<(String, Vec<f64>)> = section("PointData")
        .into_iter()
        .map(|(name, v, c)| {
            assert_eq!(v.len(), c * declared[0], "{name}");
            (name, v)
        })
        .collect();
    let verts = section("Verts");
    let cells = |name: &str| {
        verts
            .iter()
            .find(|a| a.0 == name)
            .map(|a| a.1.clone())
            .unwrap_or_default()
    };
    let (field_numbers, field_strings) = field_data(xml);
    PolyData {
        points,
        point_arrays,
        connectivity: cells("connectivity"),
        offsets: cells("offsets"),
        declared,
        compressed,
        field_numbers,
        field_strings,
    }
}

/// A binary STL reader written from the format's description: the 80-byte header, a u32
/// triangle count, then per triangle a normal and three corners (f32 little-endian) and a u16.
pub struct Stl {
    pub header: [u8; 80],
    /// Per triangle: the normal, then the corners.
    pub triangles: Vec<[[f32; 3]; 4]>,
}

pub fn read_stl(bytes: &[u8]) -> Stl {
    let header: [u8; 80] = bytes[..80].try_into().unwrap();
    let n = u32::from_le_bytes(bytes[80..84].try_into().unwrap()) as usize;
    assert_eq!(bytes.len(), 84 + 50 * n, "{n} triangles of 50 bytes");
    let f = |at: usize| f32::from_le_bytes(bytes[at..at + 4].try_into().unwrap());
    let triangles = (0..n)
        .map(|t| {
            let at = 84 + 50 * t;
            std::array::from_fn(|v| std::array::from_fn(|x| f(at + 12 * v + 4 * x)))
        })
        .collect();
    Stl { header, triangles }
}

/// One object of an OBJ file: its name (from `o`), its vertices and its triangles (0-based into
/// the object's own vertices).
pub struct ObjObject {
    pub name: String,
    pub vertices: Vec<[f64; 3]>,
    pub triangles: Vec<[usize; 3]>,
}

/// A Wavefront OBJ reader written from the format's description: `v x y z`, `f a b c` with
/// 1-based indices into the file's vertices (an index may carry `/vt/vn`), `o NAME` starting an
/// object, `#` comments (returned), other lines ignored.
pub fn read_obj(text: &str) -> (Vec<String>, Vec<ObjObject>) {
    let mut comments = Vec::new();
    let mut all: Vec<[f64; 3]> = Vec::new();
    let mut objects: Vec<(String, Vec<[usize; 3]>)> = Vec::new();
    for line in text.lines() {
        if let Some(comment) = line.strip_prefix('#') {
            comments.push(comment.trim().to_string());
            continue;
        }
        let mut words = line.split_whitespace();
        match words.next() {
            Some("v") => {
                let v: Vec<f64> = words.map(|w| w.parse().unwrap()).collect();
                assert_eq!(v.len(), 3, "{line}");
                all.push([v[0], v[1], v[2]]);
            }
            Some("o") => objects.push((words.collect::<Vec<_>>().join(" "), Vec::new())),
            Some("f") => {
                let f: Vec<usize> = words
                    .map(|w| w.split('/').next().unwrap().parse::<usize>().unwrap() - 1)
                    .collect();
                assert_eq!(f.len(), 3, "triangles only: {line}");
                objects
                    .last_mut()
                    .expect("a face before any object")
                    .1
                    .push([f[0], f[1], f[2]]);
            }
            _ => {}
        }
    }
    let objects = objects
        .into_iter()
        .map(|(name, faces)| {
            // The object's own vertices, renumbered in order of first use.
            let mut map = std::collections::BTreeMap::new();
            let mut vertices = Vec::new();
            let triangles = faces
                .iter()
                .map(|f| {
                    f.map(|i| {
                        *map.entry(i).or_insert_with(|| {
                            vertices.push(all[i]);
                            vertices.len() - 1
                        })
                    })
                })
                .collect();
            ObjObject {
                name,
                vertices,
                triangles,
            }
        })
        .collect();
    (comments, objects)
}
