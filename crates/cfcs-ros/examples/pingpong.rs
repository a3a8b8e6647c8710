//! A bare ros2-client ping-pong, the floor under any lock-step loop over DDS: `pingpong pong`
//! echoes `/ping` to `/pong`; `pingpong ping N` sends N round trips one at a time and prints
//! the median round trip and the rate. Same QoS as the nodes (reliable, keep-last 5).

use std::time::{Duration, Instant};

use cfcs_ros::args::RosArgs;
use cfcs_ros::dds::reliable;
use cfcs_ros::msg::Float64;
use cfcs_ros::params::ParamTable;
use cfcs_ros::shell::Shell;
use futures::StreamExt;

fn main() -> anyhow::Result<()> {
    let argv: Vec<String> = std::env::args().skip(1).collect();
    let role = argv.first().cloned().unwrap_or_default();
    let n: usize = argv.get(1).and_then(|s| s.parse().ok()).unwrap_or(5000);
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    rt.block_on(async move {
        let args = RosArgs::parse(&format!("pingpong_{role}"), Vec::new())?;
        let params = ParamTable::new(Vec::new(), &Default::default())?;
        let (_ctx, mut sh, _) = Shell::new(args, &params)?;
        let (out, inp) = if role == "ping" {
            ("/ping", "/pong")
        } else {
            ("/pong", "/ping")
        };
        let publisher = sh.publisher::<Float64>(out, reliable(5))?;
        let sub = sh.subscription::<Float64>(inp, reliable(5))?;
        sh.spin()?;
        let mut s = Box::pin(sub.async_stream());
        if role != "ping" {
            while let Some(Ok((m, _))) = s.next().await {
                let _ = publisher.publish(m);
                if m.data < 0.0 {
                    break;
                }
            }
            return Ok(());
        }
        // Handshake: send 0 until the first echo comes back.
        loop {
            let _ = publisher.publish(Float64 { data: 0.0 });
            if let Ok(Some(_)) = tokio::time::timeout(Duration::from_millis(200), s.next()).await {
                break;
            }
        }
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
        let total = t0.elapsed().as_secs_f64();
        let _ = publisher.publish(Float64 { data: -1.0 });
        rtt.sort_by(f64::total_cmp);
        println!(
            "ping-pong: {n} round trips, median {:.0} us, rate {:.0}/s",
            rtt[n / 2] * 1e6,
            n as f64 / total
        );
        tokio::time::sleep(Duration::from_millis(200)).await;
        Ok(())
    })
}
