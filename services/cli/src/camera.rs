//! `dom serve camera --frames DIR [--rate HZ] [--once]`: a camera from outside the plant.
//! Publishes the PNG files of DIR (sorted by name) as `dom.CameraImage` (RGB8) on
//! `plant/camera` at `--rate` frames a second, looping unless `--once`, so recorded images
//! drive `dom serve perception --source pixels` as the plant's rendered camera does
//! (docs/camera.md). Frames are numbered from 0 and stamped with the wall time since the
//! first, ns. Grey, grey + alpha, RGB and RGBA PNGs of 8 or 16 bits are converted to RGB8
//! (alpha dropped); a file that does not decode is skipped with a warning.

use anyhow::Context;
use dom_proto::msg::plant::{CameraImage, ImageEncoding};
use dom_runtime::{Node, Qos, Shutdown};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Default frame rate of `dom serve camera`, Hz (the paper's camera).
pub const DEFAULT_RATE_HZ: f64 = 30.0;

/// The PNG files of `dir`, sorted by name; fails when it cannot be read or holds none.
pub fn frame_files(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("cannot read {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x.eq_ignore_ascii_case("png")))
        .collect();
    v.sort();
    anyhow::ensure!(!v.is_empty(), "no .png file in {}", dir.display());
    Ok(v)
}

/// Decodes a PNG into (width, height, RGB8 rows).
pub fn decode_png(bytes: &[u8]) -> anyhow::Result<(u32, u32, Vec<u8>)> {
    let mut dec = png::Decoder::new(std::io::Cursor::new(bytes));
    dec.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = dec.read_info()?;
    let size = reader
        .output_buffer_size()
        .context("PNG too large for this machine")?;
    let mut buf = vec![0u8; size];
    let info = reader.next_frame(&mut buf)?;
    buf.truncate(info.buffer_size());
    let (w, h) = (info.width, info.height);
    let rgb = match info.color_type {
        png::ColorType::Rgb => buf,
        png::ColorType::Rgba => buf
            .chunks_exact(4)
            .flat_map(|p| [p[0], p[1], p[2]])
            .collect(),
        png::ColorType::Grayscale => buf.iter().flat_map(|&g| [g, g, g]).collect(),
        png::ColorType::GrayscaleAlpha => buf
            .chunks_exact(2)
            .flat_map(|p| [p[0], p[0], p[0]])
            .collect(),
        png::ColorType::Indexed => anyhow::bail!("indexed PNG not expanded"),
    };
    anyhow::ensure!(
        rgb.len() == 3 * w as usize * h as usize,
        "PNG pixel buffer has {} bytes for {w}×{h}",
        rgb.len()
    );
    Ok((w, h, rgb))
}

/// The frame `seq` of PNG `bytes`, stamped `stamp_ns`.
pub fn image_of_png(bytes: &[u8], seq: u64, stamp_ns: u64) -> anyhow::Result<CameraImage> {
    let (width, height, data) = decode_png(bytes)?;
    Ok(CameraImage {
        seq,
        stamp_ns,
        frame_id: "camera".into(),
        width,
        height,
        encoding: ImageEncoding::Rgb8,
        step: 3 * width,
        data,
    })
}

/// Publishes `files` on `plant/camera` at `rate_hz` until `shutdown` (or once through with
/// `once`); returns the frames sent.
pub async fn publish_frames(
    node: &Node,
    files: &[PathBuf],
    rate_hz: f64,
    once: bool,
    shutdown: Shutdown,
) -> anyhow::Result<u64> {
    anyhow::ensure!(
        rate_hz.is_finite() && rate_hz > 0.0,
        "--rate {rate_hz} is not a positive number of frames a second"
    );
    let out = node
        .publisher::<CameraImage>(node.keys().camera(), Qos::Command)
        .await?;
    let period = Duration::from_secs_f64(1.0 / rate_hz);
    let start = Instant::now();
    let mut tick = tokio::time::interval(period);
    let mut seq = 0u64;
    loop {
        for f in files {
            tokio::select! {
                _ = shutdown.wait() => return Ok(seq),
                _ = tick.tick() => {}
            }
            let stamp = start.elapsed().as_nanos() as u64;
            let img = std::fs::read(f)
                .map_err(anyhow::Error::from)
                .and_then(|b| image_of_png(&b, seq, stamp));
            match img {
                Ok(img) => {
                    out.put(stamp, &img).await?;
                    seq += 1;
                }
                Err(e) => tracing::warn!(file = %f.display(), error = %e, "frame skipped"),
            }
        }
        if once {
            return Ok(seq);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn png_of(w: u32, h: u32, color: png::ColorType, px: &[u8]) -> Vec<u8> {
        let mut out = Vec::new();
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(color);
        enc.set_depth(png::BitDepth::Eight);
        let mut wr = enc.write_header().unwrap();
        wr.write_image_data(px).unwrap();
        wr.finish().unwrap();
        out
    }

    #[test]
    fn pngs_become_rgb8_images() {
        let rgb = png_of(2, 1, png::ColorType::Rgb, &[1, 2, 3, 4, 5, 6]);
        let img = image_of_png(&rgb, 4, 9).unwrap();
        assert_eq!((img.width, img.height, img.step, img.seq), (2, 1, 6, 4));
        assert_eq!(img.data, vec![1, 2, 3, 4, 5, 6]);
        let rgba = png_of(1, 1, png::ColorType::Rgba, &[7, 8, 9, 255]);
        assert_eq!(image_of_png(&rgba, 0, 0).unwrap().data, vec![7, 8, 9]);
        let grey = png_of(2, 1, png::ColorType::Grayscale, &[10, 20]);
        assert_eq!(
            image_of_png(&grey, 0, 0).unwrap().data,
            vec![10, 10, 10, 20, 20, 20]
        );
        assert!(image_of_png(b"not a png", 0, 0).is_err());
        assert!(image_of_png(&rgb[..rgb.len() / 2], 0, 0).is_err());
    }

    #[test]
    fn a_png_sequence_is_published_in_order_on_plant_camera() {
        let dir = std::env::temp_dir().join(format!("dom-camera-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        for (k, v) in [(2u8, 200u8), (0, 0), (1, 100)] {
            let px = vec![v; 4 * 3 * 3];
            std::fs::write(
                dir.join(format!("f{k}.png")),
                png_of(4, 3, png::ColorType::Rgb, &px),
            )
            .unwrap();
        }
        std::fs::write(dir.join("notes.txt"), "not a frame").unwrap();
        let files = frame_files(&dir).unwrap();
        assert_eq!(files.len(), 3);
        let rt = tokio::runtime::Builder::new_multi_thread()
            .enable_all()
            .build()
            .unwrap();
        let got = rt.block_on(async {
            let session = zenoh::open(dom_runtime::embedded_config().unwrap())
                .await
                .unwrap();
            let keys = dom_proto::keys::Keys::new("camtest").unwrap();
            let node =
                Node::on_session(session.clone(), keys.clone(), dom_proto::keys::Service::Cli)
                    .await
                    .unwrap();
            let mut sub = node.subscriber::<CameraImage>(keys.camera()).await.unwrap();
            let sent = publish_frames(&node, &files, 200.0, true, Shutdown::new())
                .await
                .unwrap();
            let mut got = Vec::new();
            for _ in 0..sent {
                let r = tokio::time::timeout(Duration::from_secs(5), sub.recv())
                    .await
                    .unwrap()
                    .unwrap();
                got.push((r.msg.body.seq, r.msg.body.data[0]));
            }
            got
        });
        assert_eq!(got, vec![(0, 0), (1, 100), (2, 200)]);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
