//! The results table as Parquet: the CSV's columns and values, typed (text
//! as UTF-8 strings, numbers as doubles, an empty cell as null), with each
//! column's unit in the file's key-value metadata (`swayfit.units`, a JSON
//! object of column → unit), so that shards' files concatenate and a
//! reader needs no parsing.

use super::table::{Cell, ColumnKind, ResultRow, columns, typed_cells};
use parquet::basic::{Compression, LogicalType, Repetition, Type as PhysicalType};
use parquet::data_type::{ByteArray, ByteArrayType, DoubleType};
use parquet::errors::ParquetError;
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::types::Type;
use std::sync::Arc;

/// The metadata key of the columns' units.
pub const UNITS_KEY: &str = "swayfit.units";

/// The table of `rows` as the bytes of a Parquet file (one row group).
pub fn to_parquet(rows: &[ResultRow<'_>]) -> Result<Vec<u8>, ParquetError> {
    let cols = columns();
    let cells: Vec<Vec<Cell>> = rows.iter().map(typed_cells).collect();
    let mut out = Vec::new();
    let mut writer = SerializedFileWriter::new(&mut out, schema(&cols)?, properties(&cols))?;
    let mut group = writer.next_row_group()?;
    for (i, col) in cols.iter().enumerate() {
        let mut column = group
            .next_column()?
            .ok_or_else(|| ParquetError::General(format!("no column writer for {}", col.name)))?;
        let values = cells.iter().map(|row| &row[i]);
        match col.kind {
            ColumnKind::Text => {
                let (present, defined) = levels(values.map(|c| match c {
                    Cell::Text(s) if !s.is_empty() => Some(ByteArray::from(s.as_str())),
                    _ => None,
                }));
                column
                    .typed::<ByteArrayType>()
                    .write_batch(&present, Some(&defined), None)?;
            }
            ColumnKind::Number => {
                let (present, defined) = levels(values.map(|c| match c {
                    Cell::Number(v) => *v,
                    Cell::Text(_) => None,
                }));
                column
                    .typed::<DoubleType>()
                    .write_batch(&present, Some(&defined), None)?;
            }
        }
        column.close()?;
    }
    group.close()?;
    writer.close()?;
    Ok(out)
}

/// The values that are present and the definition level of every cell (1
/// present, 0 null), as an optional column is written.
fn levels<T>(cells: impl Iterator<Item = Option<T>>) -> (Vec<T>, Vec<i16>) {
    let mut present = Vec::new();
    let mut defined = Vec::new();
    for c in cells {
        defined.push(i16::from(c.is_some()));
        present.extend(c);
    }
    (present, defined)
}

fn schema(cols: &[super::table::Column]) -> Result<Arc<Type>, ParquetError> {
    let fields = cols
        .iter()
        .map(|c| {
            let t = match c.kind {
                ColumnKind::Text => Type::primitive_type_builder(&c.name, PhysicalType::BYTE_ARRAY)
                    .with_logical_type(Some(LogicalType::String)),
                ColumnKind::Number => Type::primitive_type_builder(&c.name, PhysicalType::DOUBLE),
            };
            Ok(Arc::new(t.with_repetition(Repetition::OPTIONAL).build()?))
        })
        .collect::<Result<Vec<_>, ParquetError>>()?;
    Ok(Arc::new(
        Type::group_type_builder("swayfit_results")
            .with_fields(fields)
            .build()?,
    ))
}

fn properties(cols: &[super::table::Column]) -> Arc<WriterProperties> {
    let units: serde_json::Map<String, serde_json::Value> = cols
        .iter()
        .filter_map(|c| Some((c.name.clone(), c.unit?.into())))
        .collect();
    Arc::new(
        WriterProperties::builder()
            .set_compression(Compression::SNAPPY)
            .set_created_by(format!("swayfit {}", env!("CARGO_PKG_VERSION")))
            .set_key_value_metadata(Some(vec![KeyValue::new(
                UNITS_KEY.to_string(),
                serde_json::Value::Object(units).to_string(),
            )]))
            .build(),
    )
}

#[cfg(test)]
mod tests {
    use super::super::table::row_without_a_fit;
    use super::*;
    use parquet::file::reader::{FileReader, SerializedFileReader};
    use parquet::record::Field;

    /// The file reads back as the CSV's values: every column, in order, of
    /// its type, nulls where the CSV is empty, and the units in the footer.
    #[test]
    fn the_parquet_table_reads_back_as_the_csv_values() {
        let mut second = row_without_a_fit("S02/EO1.txt", None, "queued", None);
        (second.duration_s, second.rate_hz) = (Some(0.1 + 0.2), None);
        let rows = [
            row_without_a_fit("S01/EO1.txt", Some("=label"), "failed", Some("cannot read")),
            second,
        ];
        let bytes = to_parquet(&rows).unwrap();
        let path =
            std::env::temp_dir().join(format!("swayfit-table-{}.parquet", std::process::id()));
        std::fs::write(&path, bytes).unwrap();
        let reader = SerializedFileReader::new(std::fs::File::open(&path).unwrap()).unwrap();
        std::fs::remove_file(&path).unwrap();
        let meta = reader.metadata().file_metadata();
        assert_eq!(meta.num_rows(), 2);
        let units: serde_json::Value = serde_json::from_str(
            meta.key_value_metadata()
                .unwrap()
                .iter()
                .find(|kv| kv.key == UNITS_KEY)
                .and_then(|kv| kv.value.as_deref())
                .unwrap(),
        )
        .unwrap();
        assert_eq!(units["duration_s"], "s");
        assert_eq!(units["kp_nm_per_deg"], "Nm/deg");
        let cols = columns();
        for (row, read) in rows.iter().zip(reader.get_row_iter(None).unwrap()) {
            let read = read.unwrap();
            let cells = typed_cells(row);
            let fields: Vec<(&String, &Field)> = read.get_column_iter().collect();
            assert_eq!(fields.len(), cols.len());
            for ((name, field), (col, cell)) in fields.iter().zip(cols.iter().zip(&cells)) {
                assert_eq!(*name, &col.name);
                match (cell, field) {
                    (Cell::Text(s), Field::Str(r)) => assert_eq!(s, r),
                    (Cell::Text(s), Field::Null) => assert!(s.is_empty(), "{name}"),
                    (Cell::Number(Some(v)), Field::Double(r)) => {
                        assert_eq!(v.to_bits(), r.to_bits())
                    }
                    (Cell::Number(None), Field::Null) => {}
                    other => panic!("{name}: {other:?}"),
                }
            }
        }
    }
}
