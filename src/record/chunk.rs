//! The records of an MCAP chunk, read in one go: decompressed (zstd, lz4 or none) into a buffer
//! kept from chunk to chunk, CRC-checked, then parsed in place, so that no message's bytes are
//! copied. (The mcap crate's ChunkReader copies every record out and starts a new zstd context
//! and output buffer for every chunk: that was half of a rebuild's time.)

use mcap::records::{ChunkHeader, Record};
use std::io::Read;

/// A chunk that claims more than this uncompressed is refused rather than allocated for
/// (rosbag2 and our recorder write chunks of about 1 MiB).
const MAX_UNCOMPRESSED_BYTES: u64 = 1 << 30;
/// Each record inside a chunk: an opcode byte and a little-endian u64 length before its body.
const RECORD_PREFIX: usize = 9;

pub struct ChunkReader {
    zstd: zstd::bulk::Decompressor<'static>,
    buffer: Vec<u8>,
}

impl ChunkReader {
    pub fn new() -> std::io::Result<Self> {
        Ok(Self {
            zstd: zstd::bulk::Decompressor::new()?,
            buffer: Vec::new(),
        })
    }

    /// Every record of the chunk whose `header` and (compressed) `data` these are, or why they
    /// cannot all be read: all or nothing.
    pub fn records<'a>(
        &'a mut self,
        header: &ChunkHeader,
        data: &'a [u8],
    ) -> Result<Vec<Record<'a>>, String> {
        if header.uncompressed_size > MAX_UNCOMPRESSED_BYTES {
            return Err(format!(
                "a chunk claims {} bytes uncompressed (at most {MAX_UNCOMPRESSED_BYTES} are read)",
                header.uncompressed_size
            ));
        }
        let size = header.uncompressed_size as usize;
        let content: &[u8] = match header.compression.as_str() {
            "" => data,
            "zstd" => {
                self.buffer.clear();
                self.buffer.reserve(size);
                self.zstd
                    .decompress_to_buffer(data, &mut self.buffer)
                    .map_err(|e| format!("zstd chunk: {e}"))?;
                &self.buffer
            }
            "lz4" => {
                self.buffer.clear();
                let decoder = lz4::Decoder::new(data).map_err(|e| format!("lz4 chunk: {e}"))?;
                // One byte more than claimed is enough to tell that it holds more.
                decoder
                    .take(size as u64 + 1)
                    .read_to_end(&mut self.buffer)
                    .map_err(|e| format!("lz4 chunk: {e}"))?;
                &self.buffer
            }
            other => {
                return Err(format!(
                    "chunk compression '{other}' is not one of zstd, lz4 or none"
                ));
            }
        };
        if content.len() != size {
            return Err(format!(
                "a chunk holds {} bytes uncompressed, its header says {size}",
                content.len()
            ));
        }
        // 0: the writer computed no CRC.
        if header.uncompressed_crc != 0 && crc32fast::hash(content) != header.uncompressed_crc {
            return Err("a chunk's CRC does not match its content".into());
        }
        parse_records(content)
    }
}

/// The records of an uncompressed chunk, borrowing their bodies from it.
fn parse_records(mut content: &[u8]) -> Result<Vec<Record<'_>>, String> {
    let mut records = Vec::new();
    while !content.is_empty() {
        let Some((prefix, rest)) = content.split_first_chunk::<RECORD_PREFIX>() else {
            return Err(format!(
                "a chunk ends within a record's opcode and length ({} bytes left)",
                content.len()
            ));
        };
        let length = u64::from_le_bytes(prefix[1..].try_into().expect("8 bytes"));
        let Some(body) = usize::try_from(length).ok().and_then(|n| rest.get(..n)) else {
            return Err(format!(
                "a record in a chunk claims {length} bytes, {} are left",
                rest.len()
            ));
        };
        records.push(mcap::parse_record(prefix[0], body).map_err(|e| e.to_string())?);
        content = &rest[body.len()..];
    }
    Ok(records)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::borrow::Cow;

    /// A chunk's uncompressed content: one Message record of channel 3 holding `data`.
    fn content(data: &[u8]) -> Vec<u8> {
        let mut body = Vec::new();
        body.extend(3u16.to_le_bytes()); // channel id
        body.extend(7u32.to_le_bytes()); // sequence
        body.extend(11u64.to_le_bytes()); // log time
        body.extend(13u64.to_le_bytes()); // publish time
        body.extend(data);
        [
            &[mcap::records::op::MESSAGE][..],
            &(body.len() as u64).to_le_bytes(),
            &body,
        ]
        .concat()
    }

    /// (The reader takes the compressed size from the data it is given.)
    fn header(content: &[u8], compression: &str) -> ChunkHeader {
        ChunkHeader {
            message_start_time: 11,
            message_end_time: 11,
            uncompressed_size: content.len() as u64,
            uncompressed_crc: crc32fast::hash(content),
            compression: compression.into(),
            compressed_size: 0,
        }
    }

    fn message_data(records: &[Record]) -> Vec<Vec<u8>> {
        records
            .iter()
            .filter_map(|r| {
                if let Record::Message { header, data } = r {
                    assert_eq!((header.channel_id, header.log_time), (3, 11));
                    Some(data.to_vec())
                } else {
                    None
                }
            })
            .collect()
    }

    #[test]
    fn every_compression_reads_back_and_uncompressed_messages_are_borrowed() {
        let plain = [content(b"first"), content(b"second")].concat();
        let zstd = zstd::bulk::compress(&plain, 3).unwrap();
        let mut lz4 = lz4::EncoderBuilder::new().build(Vec::new()).unwrap();
        std::io::Write::write_all(&mut lz4, &plain).unwrap();
        let lz4 = lz4.finish().0;
        let mut reader = ChunkReader::new().unwrap();
        for (compression, data) in [("", &plain), ("zstd", &zstd), ("lz4", &lz4)] {
            let records = reader.records(&header(&plain, compression), data).unwrap();
            assert_eq!(
                message_data(&records),
                [b"first".to_vec(), b"second".to_vec()],
                "{compression:?}"
            );
            assert!(records.iter().all(|r| matches!(
                r,
                Record::Message {
                    data: Cow::Borrowed(_),
                    ..
                }
            )));
        }
    }

    #[test]
    fn damaged_or_mis_described_chunks_are_refused_whole() {
        let plain = [content(b"first"), content(b"second")].concat();
        let mut reader = ChunkReader::new().unwrap();
        let mut flipped = plain.clone();
        *flipped.last_mut().unwrap() ^= 1;
        let error = |header: ChunkHeader, data: &[u8], reader: &mut ChunkReader| {
            reader.records(&header, data).map(|_| ()).unwrap_err()
        };
        assert!(error(header(&plain, ""), &flipped, &mut reader).contains("CRC"));
        let cut = &plain[..plain.len() - 3];
        assert!(
            error(
                ChunkHeader {
                    uncompressed_crc: 0,
                    ..header(cut, "")
                },
                cut,
                &mut reader
            )
            .contains("claims")
        );
        let zstd = zstd::bulk::compress(&plain, 3).unwrap();
        assert!(
            error(
                ChunkHeader {
                    uncompressed_size: 10,
                    ..header(&plain, "zstd")
                },
                &zstd,
                &mut reader
            )
            .contains("zstd")
        );
        assert!(
            error(
                ChunkHeader {
                    uncompressed_size: plain.len() as u64 + 1,
                    ..header(&plain, "")
                },
                &plain,
                &mut reader
            )
            .contains("header says")
        );
        assert!(
            error(
                ChunkHeader {
                    uncompressed_size: u64::MAX,
                    ..header(&plain, "zstd")
                },
                &zstd,
                &mut reader
            )
            .contains("at most")
        );
        assert!(error(header(&plain, "bz2"), &plain, &mut reader).contains("'bz2'"));
        let short = &plain[..5];
        assert!(
            error(
                ChunkHeader {
                    uncompressed_crc: 0,
                    ..header(short, "")
                },
                short,
                &mut reader
            )
            .contains("opcode and length")
        );
    }
}
