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
/// points, cells are one fewer per axis; appended raw data after '_' as a UInt64 byte count and
/// the values at each array's offset), not from dexmap's writer.
pub struct ImageData {
    pub points: [usize; 3],
    pub origin: [f64; 3],
    pub spacing: [f64; 3],
    pub cell_arrays: Vec<(String, Vec<f64>)>,
}

pub fn read_vti(bytes: &[u8]) -> ImageData {
    let marker = bytes.windows(8).position(|w| w == b"encoding").unwrap();
    let underscore = marker + bytes[marker..].iter().position(|&b| b == b'_').unwrap();
    let xml = std::str::from_utf8(&bytes[..underscore]).unwrap();
    assert!(xml.contains("type=\"ImageData\"") && xml.contains("byte_order=\"LittleEndian\""));
    assert!(xml.contains("header_type=\"UInt64\""));
    let attr = |name: &str| -> Vec<f64> {
        let at = xml.find(&format!("{name}=\"")).unwrap() + name.len() + 2;
        let end = at + xml[at..].find('"').unwrap();
        xml[at..end]
            .split_whitespace()
            .map(|v| v.parse().unwrap())
            .collect()
    };
    let extent = attr("WholeExtent");
    let points = [0, 1, 2].map(|k| (extent[2 * k + 1] - extent[2 * k]) as usize + 1);
    let cells: usize = points.iter().map(|p| p - 1).product();
    let data = &bytes[underscore + 1..];
    let cell_xml = &xml[xml.find("<CellData").unwrap()..xml.find("</CellData>").unwrap()];
    let mut cell_arrays = Vec::new();
    for decl in cell_xml.split("<DataArray").skip(1) {
        let field = |k: &str| {
            let at = decl.find(&format!("{k}=\"")).unwrap() + k.len() + 2;
            decl[at..at + decl[at..].find('"').unwrap()].to_string()
        };
        assert_eq!(field("format"), "appended");
        let offset: usize = field("offset").parse().unwrap();
        let count = u64::from_le_bytes(data[offset..offset + 8].try_into().unwrap()) as usize;
        let raw = &data[offset + 8..offset + 8 + count];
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
    }
    let o = attr("Origin");
    let sp = attr("Spacing");
    ImageData {
        points,
        origin: [o[0], o[1], o[2]],
        spacing: [sp[0], sp[1], sp[2]],
        cell_arrays,
    }
}
