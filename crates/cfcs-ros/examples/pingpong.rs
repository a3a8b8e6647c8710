//! Bare ros2-client ping-pongs, the floors under any lock-step loop over DDS.
//!
//! - `pingpong pong` echoes `/ping` to `/pong`; `pingpong ping N` sends N round trips one at a
//!   time (one `Float64` each way, reliable, keep-last 5) and prints the median round trip and
//!   the rate.
//! - `pingpong step-pong` and `pingpong step-ping N`: the same with a lock-step step's messages
//!   and QoS and nothing else: the ping sends 8 `sensor_msgs/Range` on 8 topics and one 60x80
//!   rgb8 `sensor_msgs/Image` (reliable writers), the pong reads them best effort
//!   (`dds::sensor_data`, as the brain), waking for the image and taking the ranges already
//!   read (as the brain does), and answers once all nine of the step's stamp are in with one
//!   `geometry_msgs/Twist` (a reliable writer, read best effort, as the brain's command and the
//!   simulator's `cmd_vel`). No simulation, no learning, no clock, odometry, services or
//!   diagnostics: what the design's messages cost in DDS alone.

use std::time::{Duration, Instant};

use cfcs_ros::args::RosArgs;
use cfcs_ros::dds::{best_effort, reliable, sensor_data};
use cfcs_ros::msg::{Float64, Header, Image, Range, Time, Twist, Vector3};
use cfcs_ros::params::ParamTable;
use cfcs_ros::shell::Shell;
use futures::{Stream, StreamExt};

/// The image's stamp that ends a step ping-pong.
const STOP: i32 = i32::MAX;

/// How long a ping waits for its pong's first answer before giving up.
const HANDSHAKE: Duration = Duration::from_secs(30);

/// A ping's handshake: `send` its first message every 200 ms until `answers` yields one that
/// `answered` accepts, for at most [`HANDSHAKE`] (then an error naming the `pong` role to
/// start).
async fn handshake<M, I, E>(
    answers: &mut (impl Stream<Item = Result<(M, I), E>> + Unpin),
    mut send: impl FnMut(),
    answered: impl Fn(&M) -> bool,
    pong: &str,
) -> anyhow::Result<()> {
    let deadline = Instant::now() + HANDSHAKE;
    while Instant::now() <= deadline {
        send();
        let until = tokio::time::sleep(Duration::from_millis(200));
        tokio::pin!(until);
        loop {
            tokio::select! {
                _ = &mut until => break,
                m = answers.next() => match m {
                    Some(Ok((m, _))) if answered(&m) => return Ok(()),
                    Some(_) => {}
                    None => break,
                },
            }
        }
    }
    anyhow::bail!(
        "no answer in {} s: is `pingpong {pong}` running on this ROS_DOMAIN_ID?",
        HANDSHAKE.as_secs()
    )
}

fn main() -> anyhow::Result<()> {
    let argv: Vec<String> = std::env::args().skip(1).collect();
    let role = argv.first().cloned().unwrap_or_default();
    let n: usize = argv.get(1).and_then(|s| s.parse().ok()).unwrap_or(5000);
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    rt.block_on(async move {
        let args = RosArgs::parse(&format!("pingpong_{}", role.replace('-', "_")), Vec::new())?;
        let params = ParamTable::new(Vec::new(), &Default::default())?;
        let (_ctx, sh, _) = Shell::new(args, &params)?;
        match role.as_str() {
            "ping" | "pong" => float_ping_pong(sh, role == "ping", n).await,
            "step-ping" => step_ping(sh, n).await,
            "step-pong" => step_pong(sh).await,
            _ => anyhow::bail!("usage: pingpong ping|pong|step-ping|step-pong [N]"),
        }
    })
}

/// One `Float64` each way.
async fn float_ping_pong(mut sh: Shell, ping: bool, n: usize) -> anyhow::Result<()> {
    let (out, inp) = if ping {
        ("/ping", "/pong")
    } else {
        ("/pong", "/ping")
    };
    let publisher = sh.publisher::<Float64>(out, reliable(5))?;
    let sub = sh.subscription::<Float64>(inp, reliable(5))?;
    sh.spin()?;
    let mut s = Box::pin(sub.async_stream());
    if !ping {
        while let Some(Ok((m, _))) = s.next().await {
            let _ = publisher.publish(m);
            if m.data < 0.0 {
                break;
            }
        }
        return Ok(());
    }
    handshake(
        &mut s,
        || drop(publisher.publish(Float64 { data: 0.0 })),
        |_| true,
        "pong",
    )
    .await?;
    let mut rtt = Vec::with_capacity(n);
    let t0 = Instant::now();
    for i in 1..=n {
        let t = Instant::now();
        let _ = publisher.publish(Float64 { data: i as f64 });
        while let Some(Ok((m, _))) = s.next().await {
            if m.data == i as f64 {
                break;
            }
        }
        rtt.push(t.elapsed().as_secs_f64());
    }
    report(
        "ping-pong",
        "round trips",
        &mut rtt,
        t0.elapsed().as_secs_f64(),
    );
    let _ = publisher.publish(Float64 { data: -1.0 });
    tokio::time::sleep(Duration::from_millis(200)).await;
    Ok(())
}

/// The step's stamp: step `i` as whole seconds.
fn stamp(i: i32) -> Header {
    Header {
        stamp: Time { sec: i, nanosec: 0 },
        frame_id: String::new(),
    }
}

/// The simulator's side: a step's 8 ranges and image out, the twist back.
async fn step_ping(mut sh: Shell, n: usize) -> anyhow::Result<()> {
    let ranges = (0..8)
        .map(|k| sh.publisher::<Range>(&format!("/pingpong/ir{k}"), reliable(5)))
        .collect::<Result<Vec<_>, _>>()?;
    let image = sh.publisher::<Image>("/pingpong/image_raw", reliable(5))?;
    let cmd = sh.subscription::<Twist>("/pingpong/cmd_vel", best_effort(5))?;
    sh.spin()?;
    let mut cmds = Box::pin(cmd.async_stream());
    let send = |i: i32| {
        for (k, p) in ranges.iter().enumerate() {
            let _ = p.publish(Range {
                header: stamp(i),
                radiation_type: Range::INFRARED,
                field_of_view: 1.5,
                min_range: 0.0,
                max_range: 0.05,
                range: 0.01 * k as f32,
                variance: 0.0,
            });
        }
        let _ = image.publish(Image {
            header: stamp(i),
            height: 60,
            width: 80,
            encoding: "rgb8".into(),
            is_bigendian: 0,
            step: 240,
            data: vec![(i % 251) as u8; 60 * 240],
        });
    };
    let answered = |t: &Twist, i: i32| t.linear.x == f64::from(i);
    // Step 0 (best-effort readers drop what is sent before they match).
    handshake(&mut cmds, || send(0), |t| answered(t, 0), "step-pong").await?;
    let mut rtt = Vec::with_capacity(n);
    let mut resent = 0;
    let t0 = Instant::now();
    for i in 1..=n as i32 {
        let t = Instant::now();
        send(i);
        // A sample lost on the way (best effort) is sent again after 0.5 s, as the simulator's
        // `resend_period` does; `resent` counts them.
        loop {
            match tokio::time::timeout(Duration::from_millis(500), cmds.next()).await {
                Ok(Some(Ok((m, _)))) if answered(&m, i) => break,
                Ok(Some(_)) => {}
                Ok(None) => anyhow::bail!("the command stream ended"),
                Err(_) => {
                    resent += 1;
                    send(i);
                }
            }
        }
        rtt.push(t.elapsed().as_secs_f64());
    }
    report(
        "step ping-pong (8 Range + 1 Image 60x80 out, 1 Twist back)",
        "steps",
        &mut rtt,
        t0.elapsed().as_secs_f64(),
    );
    println!("steps sent again after 0.5 s without an answer: {resent}");
    // Best effort: the stop is sent a few times, so that the pong ends even if one is lost.
    for _ in 0..4 {
        send(STOP);
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    Ok(())
}

/// The brain's side: waits for an image, takes its stamp's ranges, answers.
async fn step_pong(mut sh: Shell) -> anyhow::Result<()> {
    let ranges = (0..8)
        .map(|k| sh.subscription::<Range>(&format!("/pingpong/ir{k}"), sensor_data()))
        .collect::<Result<Vec<_>, _>>()?;
    let image = sh.subscription::<Image>("/pingpong/image_raw", sensor_data())?;
    let cmd = sh.publisher::<Twist>("/pingpong/cmd_vel", reliable(5))?;
    sh.spin()?;
    let mut streams: Vec<_> = ranges.iter().map(|s| Box::pin(s.async_stream())).collect();
    let mut images = Box::pin(image.async_stream());
    // Per range topic, the stamp of the last range taken.
    let mut latest = [i32::MIN; 8];
    while let Some(m) = images.next().await {
        let Ok((img, _)) = m else { continue };
        let t = img.header.stamp.sec;
        if t == STOP {
            break;
        }
        for (k, s) in streams.iter_mut().enumerate() {
            while latest[k] < t {
                match s.next().await {
                    Some(Ok((r, _))) => latest[k] = r.header.stamp.sec,
                    Some(Err(_)) => {}
                    None => return Ok(()),
                }
            }
        }
        if latest.iter().all(|&s| s == t) {
            let _ = cmd.publish(Twist {
                linear: Vector3 {
                    x: f64::from(t),
                    ..Default::default()
                },
                angular: Vector3::default(),
            });
        }
    }
    Ok(())
}

/// Prints the median round trip and the rate of `what`.
fn report(name: &str, what: &str, rtt: &mut [f64], total: f64) {
    rtt.sort_by(f64::total_cmp);
    let n = rtt.len();
    println!(
        "{name}: {n} {what}, median {:.0} us, rate {:.0}/s",
        rtt[n / 2] * 1e6,
        n as f64 / total
    );
}
