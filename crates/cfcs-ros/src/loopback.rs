//! Loopback-only UDP for localhost-only discovery. RustDDS 0.15.1 binds every socket to
//! `0.0.0.0` whatever `with_only_networks` says (`docs/UPSTREAM.md`), so another host can reach
//! the nodes' RTPS ports, and one crafted datagram from it kills them. Binding is RustDDS's
//! business; filtering is ours: a classic BPF socket filter on each IPv4 UDP socket of the
//! process drops every datagram whose source is not in 127.0.0.0/8 before RustDDS reads it.

use std::io;

/// Attaches the loopback-source filter to every IPv4 UDP socket this process has open (call it
/// once the DDS participant exists: RustDDS opens its sockets when it is built). Returns how
/// many sockets now carry it. On other systems than Linux, does nothing and returns 0.
pub fn restrict_udp_to_loopback() -> io::Result<usize> {
    imp::restrict()
}

/// Whether the socket `fd` carries a filter (`SO_GET_FILTER`: its length in instructions > 0).
#[cfg(all(test, target_os = "linux"))]
fn has_filter(fd: std::os::fd::RawFd) -> bool {
    imp::filter_len(fd).is_some_and(|n| n > 0)
}

#[cfg(target_os = "linux")]
mod imp {
    use std::io;
    use std::mem::size_of;
    use std::os::fd::RawFd;

    use libc::{c_int, c_void, sock_filter, sock_fprog, socklen_t};

    /// Classic BPF's offset of the network header (`SKF_NET_OFF`, linux/filter.h).
    const SKF_NET_OFF: i32 = -0x100000;

    const fn op(code: u32, k: u32, jt: u8, jf: u8) -> sock_filter {
        sock_filter {
            code: code as u16,
            jt,
            jf,
            k,
        }
    }

    /// `A = ip.saddr; A &= 255.0.0.0; accept if A == 127.0.0.0, else drop`.
    const PROGRAM: [sock_filter; 5] = [
        op(
            libc::BPF_LD | libc::BPF_W | libc::BPF_ABS,
            (SKF_NET_OFF + 12) as u32,
            0,
            0,
        ),
        op(
            libc::BPF_ALU | libc::BPF_AND | libc::BPF_K,
            0xff00_0000,
            0,
            0,
        ),
        op(
            libc::BPF_JMP | libc::BPF_JEQ | libc::BPF_K,
            0x7f00_0000,
            0,
            1,
        ),
        op(libc::BPF_RET | libc::BPF_K, u32::MAX, 0, 0),
        op(libc::BPF_RET | libc::BPF_K, 0, 0, 0),
    ];

    fn int_opt(fd: RawFd, name: c_int) -> Option<c_int> {
        let mut v: c_int = 0;
        let mut len = size_of::<c_int>() as socklen_t;
        // SAFETY: `v` and `len` are valid for writes of the sizes given.
        let r = unsafe {
            libc::getsockopt(
                fd,
                libc::SOL_SOCKET,
                name,
                (&mut v as *mut c_int).cast::<c_void>(),
                &mut len,
            )
        };
        (r == 0).then_some(v)
    }

    fn is_udp4(fd: RawFd) -> bool {
        int_opt(fd, libc::SO_TYPE) == Some(libc::SOCK_DGRAM)
            && int_opt(fd, libc::SO_DOMAIN) == Some(libc::AF_INET)
    }

    fn attach(fd: RawFd) -> io::Result<()> {
        let prog = sock_fprog {
            len: PROGRAM.len() as u16,
            filter: PROGRAM.as_ptr().cast_mut(),
        };
        // SAFETY: `prog` points at PROGRAM, which outlives the call; the kernel copies it.
        let r = unsafe {
            libc::setsockopt(
                fd,
                libc::SOL_SOCKET,
                libc::SO_ATTACH_FILTER,
                (&prog as *const sock_fprog).cast::<c_void>(),
                size_of::<sock_fprog>() as socklen_t,
            )
        };
        if r == 0 {
            Ok(())
        } else {
            Err(io::Error::last_os_error())
        }
    }

    /// The attached filter's length in instructions (`SO_GET_FILTER` with no buffer).
    #[cfg(test)]
    pub fn filter_len(fd: RawFd) -> Option<usize> {
        let mut len: socklen_t = 0;
        // SAFETY: a null buffer with length 0 asks only for the length.
        let r = unsafe {
            libc::getsockopt(
                fd,
                libc::SOL_SOCKET,
                libc::SO_ATTACH_FILTER,
                std::ptr::null_mut(),
                &mut len,
            )
        };
        (r == 0).then_some(len as usize)
    }

    pub fn restrict() -> io::Result<usize> {
        let fds: Vec<RawFd> = std::fs::read_dir("/proc/self/fd")?
            .filter_map(|e| e.ok()?.file_name().to_str()?.parse().ok())
            .collect();
        let mut n = 0;
        for fd in fds {
            if is_udp4(fd) {
                attach(fd)?;
                n += 1;
            }
        }
        Ok(n)
    }
}

#[cfg(not(target_os = "linux"))]
mod imp {
    pub fn restrict() -> std::io::Result<usize> {
        Ok(0)
    }
}

#[cfg(all(test, target_os = "linux"))]
mod tests {
    use super::*;
    use std::net::{Ipv4Addr, UdpSocket};
    use std::os::fd::AsRawFd;
    use std::time::Duration;

    #[test]
    fn a_filtered_socket_takes_loopback_datagrams_and_its_filter_is_attached() {
        let rx = UdpSocket::bind((Ipv4Addr::UNSPECIFIED, 0)).unwrap();
        rx.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
        assert!(!has_filter(rx.as_raw_fd()));
        assert!(restrict_udp_to_loopback().unwrap() >= 1);
        assert!(has_filter(rx.as_raw_fd()));
        let port = rx.local_addr().unwrap().port();
        let tx = UdpSocket::bind((Ipv4Addr::LOCALHOST, 0)).unwrap();
        tx.send_to(b"hello", (Ipv4Addr::LOCALHOST, port)).unwrap();
        let mut buf = [0; 16];
        let (n, from) = rx.recv_from(&mut buf).unwrap();
        assert_eq!(
            (&buf[..n], from.ip()),
            (&b"hello"[..], Ipv4Addr::LOCALHOST.into())
        );
    }
}
