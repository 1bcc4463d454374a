//! Reading the CSV files the CLI writes, shared by test files (`mod csv_rows;`).

#![allow(dead_code)]

use std::collections::HashMap;
use std::path::Path;

/// The rows of a headed CSV file (no quoted fields) as header → cell maps; every row must have
/// as many cells as the header.
pub fn read_csv(path: &Path) -> Vec<HashMap<String, String>> {
    let s = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = s.lines();
    let head: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    lines
        .map(|l| {
            let cells: Vec<String> = l.split(',').map(String::from).collect();
            assert_eq!(cells.len(), head.len(), "{}: row {l:?}", path.display());
            head.iter().cloned().zip(cells).collect()
        })
        .collect()
}
