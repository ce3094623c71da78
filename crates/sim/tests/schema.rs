//! The one schema (`softtouch_sim::schema`) is `Record`'s serde fields, no more, no less.

use softtouch_sim::schema::{self, Codes, Dtype, Shape};
use softtouch_sim::{Record, NJ};

/// The field names as serde_json sees them (an independent serializer), in order.
fn serde_fields() -> Vec<(String, serde_json::Value)> {
    let v = serde_json::to_value(Record::default()).unwrap();
    let serde_json::Value::Object(map) = v else {
        panic!("Record serialises as an object")
    };
    map.into_iter().collect()
}

#[test]
fn schema_fields_are_records_serde_fields() {
    let names: Vec<&str> = schema::fields().iter().map(|f| f.name).collect();
    let mut from_serde: Vec<String> = serde_fields().into_iter().map(|(k, _)| k).collect();
    let mut sorted: Vec<String> = names.iter().map(|s| s.to_string()).collect();
    sorted.sort();
    from_serde.sort();
    assert_eq!(sorted, from_serde);
    // Shapes and types follow the values.
    for (k, v) in serde_fields() {
        let f = schema::field(&k).unwrap();
        match &v {
            serde_json::Value::Array(a) => {
                assert_eq!(f.shape, Shape::PerJoint, "{k}");
                assert_eq!(a.len(), NJ, "{k}");
            }
            _ => assert_eq!(f.shape, Shape::Scalar, "{k}"),
        }
    }
}

#[test]
fn every_field_has_a_unit_or_codes_and_a_description() {
    for f in schema::fields() {
        assert!(!f.description.is_empty(), "{}: no description", f.name);
        match f.dtype {
            Dtype::U8 => assert!(f.codes.is_some(), "{}: a code without a table", f.name),
            Dtype::F64 => assert!(!f.unit.is_empty(), "{}: no unit", f.name),
        }
    }
    assert_eq!(schema::field("mode").unwrap().codes, Some(Codes::Mode));
    assert_eq!(schema::field("hold").unwrap().codes, Some(Codes::Hold));
    assert_eq!(schema::field("fault").unwrap().codes, Some(Codes::Fault));
    assert_eq!(schema::field("time").unwrap().shape, Shape::Scalar);
    // The renamed field (`Record::t`) keeps the log's and Python's name.
    assert!(schema::field("t").is_none());
}

#[test]
fn columns_hold_every_record() {
    let model = softtouch_sim::ArmModel::bundled();
    let cfg = softtouch_sim::ScenarioConfig {
        duration: 0.05,
        ..Default::default()
    };
    let r = softtouch_sim::run(&model, &cfg).unwrap();
    let cols = schema::columns(&r.records);
    assert_eq!(cols.len(), schema::fields().len());
    for (f, c) in &cols {
        let per = if f.shape == Shape::PerJoint { NJ } else { 1 };
        let len = match c {
            schema::ColumnData::F64(v) => v.len(),
            schema::ColumnData::U8(v) => v.len(),
        };
        assert_eq!(len, r.records.len() * per, "{}", f.name);
    }
    let time = cols.iter().find(|(f, _)| f.name == "time").unwrap();
    let schema::ColumnData::F64(t) = &time.1 else {
        panic!("time is f64")
    };
    assert_eq!(t[0], r.records[0].t);
}
