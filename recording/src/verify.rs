//! [`check`]: the CRCs of a recording, record by record, before anything is read from it.
//!
//! An MCAP file is a sequence of records (opcode: 1 byte, length: u64 little-endian, body)
//! between two magics. The walk follows the records from the start and checks the three CRCs
//! the writer computes (see [`super::read`]); it needs nothing but the bytes, so a file cut
//! short (no data end record, no footer) is checked as far as it goes.

use std::path::PathBuf;

use mcap::records::{Record, op};

/// Opcode and length in front of every record.
const RECORD_HEAD: usize = 1 + 8;
/// Footer body: summary_start (u64), summary_offset_start (u64), summary_crc (u32).
const FOOTER_BODY: usize = 8 + 8 + 4;

/// What is wrong with a damaged record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Problem {
    /// The CRC saved in the file is not the CRC of the bytes it covers.
    Crc {
        /// The CRC the writer saved.
        saved: u32,
        /// The CRC of the bytes as they are now.
        computed: u32,
    },
    /// The record cannot be parsed where the file says it is whole (it ends with its footer
    /// and end magic): a damaged length or header.
    Malformed(String),
}

/// A recording that fails its checks: which file, which record, what is wrong. Printed as one
/// line: `run.mcap: chunk 3 at byte 81234 is damaged: saved CRC 0x…, computed 0x…`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Damaged {
    /// The file.
    pub path: PathBuf,
    /// The record: `chunk N at byte B` (chunks counted from 1 in file order, B the offset of
    /// the chunk record's opcode), `the data section (bytes 0 to B)`, `the summary section
    /// (bytes A to B)`, or `the record at byte B (opcode 0xNN)`.
    pub record: String,
    /// What is wrong with it.
    pub problem: Problem,
}

impl std::fmt::Display for Damaged {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.problem {
            Problem::Crc { saved, computed } => write!(
                f,
                "{}: {} is damaged: saved CRC {saved:#010x}, computed {computed:#010x}",
                self.path.display(),
                self.record
            ),
            Problem::Malformed(why) => write!(
                f,
                "{}: {} is damaged: {why}",
                self.path.display(),
                self.record
            ),
        }
    }
}

impl std::error::Error for Damaged {}

/// What the checks covered (the file passed them).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Checked {
    /// Complete chunks whose CRC was checked (chunks with a CRC of 0, "not computed", are
    /// counted in `chunks_without_crc` instead).
    pub chunks: u64,
    /// Complete chunks that carry no CRC (0).
    pub chunks_without_crc: u64,
    /// The data section's CRC was checked (the file has its data end record and its CRC is
    /// not 0).
    pub data_section: bool,
    /// The summary section's CRC was checked (the file has its footer and its CRC is not 0).
    pub summary_section: bool,
}

/// The result of a walk over a file that is not damaged.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub(super) struct Walk {
    pub checked: Checked,
    /// `Some(reason)`: the file ends before its data end record (a killed recorder).
    pub cut: Option<String>,
}

/// A damaged record, before the path is known.
type Damage = (String, Problem);

fn malformed(record: String, why: impl std::fmt::Display) -> Damage {
    (record, Problem::Malformed(why.to_string()))
}

/// The largest uncompressed chunk the checker accepts (1 GiB; the recorder writes chunks of
/// `Options::chunk_bytes`, 256 KiB by default).
pub const MAX_CHUNK_BYTES: u64 = 1 << 30;

/// Checks chunk `n` (from 1), whose record starts at byte `at`.
fn check_chunk(n: u64, at: usize, body: &[u8], checked: &mut Checked) -> Result<(), Damage> {
    let name = || format!("chunk {n} at byte {at}");
    let (header, data) = match mcap::read::parse_record(op::CHUNK, body) {
        Ok(Record::Chunk { header, data }) => (header, data),
        Ok(_) => unreachable!("parse_record(CHUNK) returns a chunk"),
        Err(e) => return Err(malformed(name(), e)),
    };
    let saved = header.uncompressed_crc;
    if saved == 0 {
        checked.chunks_without_crc += 1;
        return Ok(());
    }
    if header.compression.is_empty() {
        let computed = crc32fast::hash(&data);
        if computed != saved {
            return Err((name(), Problem::Crc { saved, computed }));
        }
    } else if header.compression == "zstd" {
        // decompressed here, into at most the size the chunk's header says (itself bounded),
        // and its CRC checked before any record in it is parsed: a damaged stream can
        // decompress to garbage whose record lengths would ask for any allocation
        let size = usize::try_from(header.uncompressed_size)
            .ok()
            .filter(|&s| s as u64 <= MAX_CHUNK_BYTES)
            .ok_or_else(|| {
                malformed(
                    name(),
                    format!(
                        "its header says {} bytes uncompressed, more than the {MAX_CHUNK_BYTES} a chunk may hold",
                        header.uncompressed_size
                    ),
                )
            })?;
        let plain = zstd::bulk::decompress(&data, size)
            .map_err(|e| malformed(name(), format!("zstd: {e}")))?;
        if plain.len() != size {
            return Err(malformed(
                name(),
                format!(
                    "{} bytes once decompressed, its header says {size}",
                    plain.len()
                ),
            ));
        }
        let computed = crc32fast::hash(&plain);
        if computed != saved {
            return Err((name(), Problem::Crc { saved, computed }));
        }
    } else {
        return Err(malformed(
            name(),
            format!(
                "compression {:?} (this reader knows zstd)",
                header.compression
            ),
        ));
    }
    checked.chunks += 1;
    Ok(())
}

/// Walks the records of `bytes` (which start with MCAP's magic) and checks every complete
/// chunk's CRC, the data section's CRC (the data end record's `data_section_crc`: all bytes
/// from the file's start up to that record) and the summary section's (the footer's
/// `summary_crc`: all bytes after the data end record up to the footer's own CRC field). A
/// CRC of 0 means "not computed" and is not checked. A file that ends before its data end
/// record is cut, not damaged, unless it ends with MCAP's end magic (then its records should
/// lead to it, and a length that does not is damage).
pub(super) fn check(bytes: &[u8]) -> Result<Walk, Damage> {
    let magic = mcap::MAGIC;
    debug_assert!(bytes.starts_with(magic));
    // the file says it is whole: it ends with the end magic after a footer's worth of bytes
    let whole =
        bytes.len() >= 2 * magic.len() + RECORD_HEAD + FOOTER_BODY && bytes.ends_with(magic);
    let mut checked = Checked::default();
    let mut pos = magic.len();
    let mut chunks = 0u64;
    // the offset just past the data end record
    let mut data_end: Option<usize> = None;
    let cut = loop {
        let rest = bytes.len() - pos;
        let ends_inside = |what: String| -> Result<Option<String>, Damage> {
            if data_end.is_some() {
                // cut inside the summary section: the data section is whole and checked
                Ok(None)
            } else if whole {
                Err(malformed(
                    format!("the record at byte {pos}"),
                    format!("{what}, but the file ends with its end magic"),
                ))
            } else {
                Ok(Some(format!(
                    "the file ends {what}, after {chunks} complete chunks (the recorder did not finish)"
                )))
            }
        };
        if rest == 0 {
            break ends_inside("without its data end record".to_string())?;
        }
        if rest < RECORD_HEAD {
            break ends_inside(format!("inside a record header at byte {pos}"))?;
        }
        let opcode = bytes[pos];
        let len = u64::from_le_bytes(bytes[pos + 1..pos + RECORD_HEAD].try_into().unwrap());
        let end = usize::try_from(len)
            .ok()
            .and_then(|l| (pos + RECORD_HEAD).checked_add(l))
            .filter(|&e| e <= bytes.len());
        let Some(end) = end else {
            break ends_inside(format!(
                "inside a record (opcode {opcode:#04x} at byte {pos}, {len} bytes long, {} in the file)",
                rest - RECORD_HEAD
            ))?;
        };
        let body = &bytes[pos + RECORD_HEAD..end];
        match opcode {
            op::CHUNK => {
                chunks += 1;
                check_chunk(chunks, pos, body, &mut checked)?;
            }
            op::DATA_END => {
                let name = || format!("the data section (bytes 0 to {pos})");
                let Some(saved) = body.get(..4) else {
                    return Err(malformed(name(), "its data end record is too short"));
                };
                let saved = u32::from_le_bytes(saved.try_into().unwrap());
                if saved != 0 {
                    let computed = crc32fast::hash(&bytes[..pos]);
                    if computed != saved {
                        return Err((name(), Problem::Crc { saved, computed }));
                    }
                    checked.data_section = true;
                }
                data_end = Some(end);
            }
            op::FOOTER => {
                let Some(start) = data_end else {
                    return Err(malformed(
                        format!("the footer at byte {pos}"),
                        "it comes before the data end record",
                    ));
                };
                let name = || format!("the summary section (bytes {start} to {pos})");
                if body.len() < FOOTER_BODY {
                    return Err(malformed(name(), "its footer is too short"));
                }
                let saved = u32::from_le_bytes(body[16..20].try_into().unwrap());
                if saved != 0 {
                    let computed = crc32fast::hash(&bytes[start..pos + RECORD_HEAD + 16]);
                    if computed != saved {
                        return Err((name(), Problem::Crc { saved, computed }));
                    }
                    checked.summary_section = true;
                }
                let tail = &bytes[end..];
                if tail != magic && !(magic.starts_with(tail)) {
                    return Err(malformed(
                        format!("the end of the file (byte {end})"),
                        format!(
                            "{} bytes after the footer that are not MCAP's end magic",
                            tail.len()
                        ),
                    ));
                }
                break None;
            }
            _ => {}
        }
        pos = end;
    };
    Ok(Walk { checked, cut })
}

#[cfg(test)]
mod tests {
    use std::path::{Path, PathBuf};

    use common::wire::{StateSample, TorqueSample, WIRE_VERSION};

    use super::*;
    use crate::{Options, ReadOptions, Writer, read, read_with};

    const CYCLES: u64 = 200;

    fn state(seq: u64) -> StateSample {
        StateSample {
            seq,
            publish_ns: 1_000_000 + seq * 10_000_000,
            period_ns: 10_000_000,
            incarnation: 7,
            theta: 0.1 / (seq as f64 + 1.0),
            theta_dot: -0.01 * seq as f64,
            y: 0.123_456_789 * seq as f64,
            omega0: 2.5,
            u_applied: 0.0,
            model: 0,
            layout_version: WIRE_VERSION,
            flags: 0,
            skipped_periods: 0,
        }
    }

    /// Removes the test's directory when the test ends.
    struct Scratch(PathBuf);

    impl Drop for Scratch {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    /// A finished recording of [`CYCLES`] cycles in small (4 KiB) uncompressed chunks (so
    /// that a test can flip a digit of a value), in a fresh file (removed with the returned
    /// guard).
    fn recording(name: &str) -> (PathBuf, Scratch) {
        recording_with(name, false)
    }

    /// As [`recording`], the chunks compressed or not.
    fn recording_with(name: &str, compress: bool) -> (PathBuf, Scratch) {
        let dir =
            std::env::temp_dir().join(format!("pendulum-rt-verify-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("run.mcap");
        let mut w = Writer::create(
            &path,
            Options {
                chunk_bytes: 4096,
                reserve_bytes: 0,
                compress,
            },
        )
        .unwrap();
        for k in 0..CYCLES {
            let s = state(k);
            w.state(&s).unwrap();
            let t = TorqueSample {
                state_recv_ns: s.publish_ns + 2_000,
                publish_ns: s.publish_ns + 5_000,
                u: -0.5 * s.theta,
                ..TorqueSample::reply(&s, 9, 0)
            };
            w.torque(&t).unwrap();
        }
        w.finish(None).unwrap();
        (path, Scratch(dir))
    }

    /// The top-level records of a file: (opcode, offset of the opcode, offset past the end).
    fn records(bytes: &[u8]) -> Vec<(u8, usize, usize)> {
        let mut out = Vec::new();
        let mut pos = mcap::MAGIC.len();
        while pos + RECORD_HEAD <= bytes.len() - mcap::MAGIC.len() {
            let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
            out.push((bytes[pos], pos, pos + RECORD_HEAD + len));
            pos += RECORD_HEAD + len;
        }
        out
    }

    fn damaged(path: &Path) -> Damaged {
        let e = read(path).expect_err("a damaged file is refused");
        let line = format!("{e:#}");
        assert!(!line.contains('\n'), "one line: {line}");
        assert!(line.starts_with(&path.display().to_string()), "{line}");
        e.downcast::<Damaged>()
            .unwrap_or_else(|e| panic!("not a Damaged error: {e:#}"))
    }

    #[test]
    fn a_whole_recording_passes_every_check() {
        let (path, _scratch) = recording("whole");
        let r = read(&path).unwrap();
        assert!(r.cut.is_none(), "{:?}", r.cut);
        assert_eq!(r.states.len(), CYCLES as usize);
        let c = r.checked.expect("checked");
        assert!(c.chunks >= 3, "{c:?}: small chunks, several of them");
        assert_eq!(c.chunks_without_crc, 0);
        assert!(c.data_section && c.summary_section, "{c:?}");
        let n = records(&std::fs::read(&path).unwrap())
            .iter()
            .filter(|r| r.0 == op::CHUNK)
            .count();
        assert_eq!(c.chunks, n as u64);
        // unchecked, the same messages
        let u = read_with(&path, ReadOptions { verify: false }).unwrap();
        assert!(u.checked.is_none());
        assert_eq!(u.states.len(), r.states.len());
    }

    #[test]
    fn a_compressed_recording_reads_the_same_messages_in_fewer_bytes() {
        let (plain, _a) = recording_with("plain", false);
        let (packed, _b) = recording_with("packed", true);
        let (p, z) = (read(&plain).unwrap(), read(&packed).unwrap());
        assert_eq!(p.states, z.states);
        assert_eq!(p.torques, z.torques);
        assert_eq!(p.timings, z.timings);
        assert_eq!(z.message_version().unwrap(), crate::MESSAGE_VERSION);
        let c = z.checked.expect("checked");
        assert!(c.chunks >= 2 && c.chunks_without_crc == 0, "{c:?}");
        let (lp, lz) = (
            std::fs::metadata(&plain).unwrap().len(),
            std::fs::metadata(&packed).unwrap().len(),
        );
        assert!(lz * 2 < lp, "compressed {lz} B, plain {lp} B");
    }

    #[test]
    fn a_flipped_byte_in_a_compressed_chunk_names_the_chunk() {
        let (path, _scratch) = recording_with("zchunk", true);
        let mut bytes = std::fs::read(&path).unwrap();
        let (_, at, end) = *records(&bytes)
            .iter()
            .filter(|r| r.0 == op::CHUNK)
            .nth(1)
            .expect("a second chunk");
        // a byte in the middle of the compressed records (past the chunk's header fields)
        let i = at + (end - at) * 2 / 3;
        bytes[i] ^= 0x10;
        std::fs::write(&path, &bytes).unwrap();
        let d = damaged(&path);
        assert_eq!(d.record, format!("chunk 2 at byte {at}"), "{d}");
    }

    /// Every byte of a compressed chunk flipped in turn (a CI rehearsal's recording once
    /// decompressed, damaged, to garbage whose record lengths asked mcap's chunk reader for a
    /// 3.8e18-byte allocation and aborted the replay): each one is refused, none aborts, and
    /// nearly all are refused as the chunk.
    #[test]
    fn no_flipped_byte_of_a_compressed_chunk_aborts_or_passes() {
        let (path, _scratch) = recording_with("zevery", true);
        let good = std::fs::read(&path).unwrap();
        let (_, at, end) = *records(&good)
            .iter()
            .filter(|r| r.0 == op::CHUNK)
            .nth(1)
            .expect("a second chunk");
        // the chunk's CRC covers its records once decompressed, the data section's CRC every
        // byte: each flip is refused by one of the two (a flip in the chunk's header fields, or
        // one zstd decodes to the same output, by the data section's)
        let chunk = format!("chunk 2 at byte {at}");
        let (mut flips, mut by_chunk) = (0, 0);
        for i in at + RECORD_HEAD..end {
            let mut bytes = good.clone();
            bytes[i] ^= 0x10;
            std::fs::write(&path, &bytes).unwrap();
            let d = damaged(&path);
            flips += 1;
            by_chunk += usize::from(d.record == chunk);
        }
        assert!(flips > 100, "{flips} flips");
        assert!(
            by_chunk * 10 > flips * 9,
            "{by_chunk} of {flips} flips refused as the chunk"
        );
    }

    #[test]
    fn a_flipped_digit_in_a_chunk_names_the_chunk_and_both_crcs() {
        let (path, _scratch) = recording("chunk");
        let mut bytes = std::fs::read(&path).unwrap();
        let chunks: Vec<_> = records(&bytes)
            .into_iter()
            .filter(|r| r.0 == op::CHUNK)
            .collect();
        let (_, at, end) = chunks[1];
        // one nonzero digit of a `"y":` value in the second chunk (within the value)
        let key = b"\"y\":";
        let d = (at..end - key.len())
            .filter(|&j| &bytes[j..j + key.len()] == key)
            .find_map(|j| {
                (j + key.len()..end)
                    .take_while(|&v| !matches!(bytes[v], b',' | b'}'))
                    .find(|&v| bytes[v].is_ascii_digit() && bytes[v] != b'0')
            })
            .expect("a nonzero y value in chunk 2");
        bytes[d] = if bytes[d] == b'9' { b'8' } else { bytes[d] + 1 };
        std::fs::write(&path, &bytes).unwrap();

        let e = damaged(&path);
        assert_eq!(e.record, format!("chunk 2 at byte {at}"));
        let Problem::Crc { saved, computed } = e.problem else {
            panic!("{e}")
        };
        assert_ne!(saved, computed);
        assert_eq!(
            e.to_string(),
            format!(
                "{}: chunk 2 at byte {at} is damaged: saved CRC {saved:#010x}, computed {computed:#010x}",
                path.display()
            )
        );
        // told not to check, the reader reads it (with the changed value)
        let r = read_with(&path, ReadOptions { verify: false }).unwrap();
        assert!(r.cut.is_none(), "{:?}", r.cut);
        assert_eq!(r.states.len(), CYCLES as usize);
        let changed = r.states.iter().filter(|s| s.y != state(s.seq).y).count();
        assert_eq!(changed, 1, "the flipped digit is read as it is");
    }

    #[test]
    fn a_flipped_byte_outside_the_chunks_is_the_data_section() {
        let (path, _scratch) = recording("data");
        let mut bytes = std::fs::read(&path).unwrap();
        // a metadata record (the recorder's counters) lies outside every chunk
        let (_, at, _) = records(&bytes)
            .into_iter()
            .find(|r| r.0 == op::METADATA)
            .expect("a metadata record");
        let data_end = records(&bytes)
            .into_iter()
            .find(|r| r.0 == op::DATA_END)
            .unwrap()
            .1;
        bytes[at + RECORD_HEAD + 6] ^= 0x01;
        std::fs::write(&path, &bytes).unwrap();
        let e = damaged(&path);
        assert_eq!(
            e.record,
            format!("the data section (bytes 0 to {data_end})")
        );
        assert!(matches!(e.problem, Problem::Crc { .. }), "{e}");
    }

    #[test]
    fn a_flipped_byte_in_the_summary_is_the_summary_section() {
        let (path, _scratch) = recording("summary");
        let mut bytes = std::fs::read(&path).unwrap();
        let recs = records(&bytes);
        let (_, _, start) = *recs.iter().find(|r| r.0 == op::DATA_END).unwrap();
        let (_, footer, _) = *recs.iter().find(|r| r.0 == op::FOOTER).unwrap();
        // a chunk index's message end time, say: the middle of the summary section
        bytes[(start + footer) / 2] ^= 0x10;
        std::fs::write(&path, &bytes).unwrap();
        let e = damaged(&path);
        assert_eq!(
            e.record,
            format!("the summary section (bytes {start} to {footer})")
        );
        assert!(matches!(e.problem, Problem::Crc { .. }), "{e}");
        assert!(e.to_string().contains("saved CRC 0x"), "{e}");
    }

    #[test]
    fn a_damaged_record_length_in_a_whole_file_is_damage_not_a_cut() {
        let (path, _scratch) = recording("length");
        let mut bytes = std::fs::read(&path).unwrap();
        let (_, at, _) = records(&bytes)
            .into_iter()
            .find(|r| r.0 == op::CHUNK)
            .unwrap();
        bytes[at + 6] ^= 0x40; // a length of terabytes
        std::fs::write(&path, &bytes).unwrap();
        let e = damaged(&path);
        assert_eq!(e.record, format!("the record at byte {at}"));
        assert!(matches!(e.problem, Problem::Malformed(_)), "{e}");
    }

    #[test]
    fn a_file_cut_short_is_cut_not_damaged_and_its_complete_chunks_are_checked() {
        let (path, _scratch) = recording("cut");
        let whole = std::fs::read(&path).unwrap();
        let chunks: Vec<_> = records(&whole)
            .into_iter()
            .filter(|r| r.0 == op::CHUNK)
            .collect();
        // inside the third chunk: two complete chunks before it
        let (_, at, end) = chunks[2];
        std::fs::write(&path, &whole[..(at + end) / 2]).unwrap();
        let r = read(&path).unwrap();
        let why = r.cut.as_deref().expect("marked cut");
        assert!(why.contains("after 2 complete chunks"), "{why}");
        let c = r.checked.unwrap();
        assert_eq!(c.chunks, 2);
        assert!(!c.data_section && !c.summary_section, "{c:?}");
        assert!(!r.states.is_empty() && r.states.len() < CYCLES as usize);
        for (i, s) in r.states.iter().enumerate() {
            assert_eq!(s.seq, i as u64);
        }
        // cut right after a complete chunk's message indexes, before the next record
        std::fs::write(&path, &whole[..at]).unwrap();
        let r = read(&path).unwrap();
        assert!(r.cut.is_some());
        assert_eq!(r.checked.unwrap().chunks, 2);
        // a cut file whose complete chunk is damaged is damaged
        let mut bytes = whole[..(at + end) / 2].to_vec();
        let (_, a1, e1) = chunks[1];
        bytes[(a1 + e1) / 2] ^= 0x01;
        std::fs::write(&path, &bytes).unwrap();
        assert_eq!(damaged(&path).record, format!("chunk 2 at byte {a1}"));
        // cut inside the summary section: the data section is whole (its CRC checked)
        let (_, de, _) = records(&whole)
            .into_iter()
            .find(|r| r.0 == op::DATA_END)
            .unwrap();
        std::fs::write(&path, &whole[..de + 40]).unwrap();
        let r = read(&path).unwrap();
        assert!(r.cut.is_none(), "{:?}", r.cut);
        assert_eq!(r.states.len(), CYCLES as usize);
        let c = r.checked.unwrap();
        assert!(c.data_section && !c.summary_section, "{c:?}");
        assert!(
            r.counters().is_some(),
            "the recorder's metadata is in the data section"
        );
        // nothing but part of the magic: cut, empty
        std::fs::write(&path, &whole[..3]).unwrap();
        let r = read(&path).unwrap();
        assert!(r.cut.is_some() && r.states.is_empty());
    }
}
