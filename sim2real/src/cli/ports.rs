//! `softrod-real ports`: the serial ports the OS knows (via `serialport`, sysfs scan, no libudev).

use super::CliResult;
use std::io::Write;

/// Flags of `ports`.
#[derive(Debug, clap::Args)]
pub struct PortsArgs {
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Lists the ports.
pub fn run(args: PortsArgs, out: &mut dyn Write) -> CliResult {
    let ports = serialport::available_ports().map_err(|e| format!("cannot list serial ports: {e}"))?;
    let rows: Vec<serde_json::Value> = ports
        .iter()
        .map(|p| {
            let kind = match &p.port_type {
                serialport::SerialPortType::UsbPort(u) => format!("usb {:04x}:{:04x}", u.vid, u.pid),
                serialport::SerialPortType::PciPort => "pci".into(),
                serialport::SerialPortType::BluetoothPort => "bluetooth".into(),
                serialport::SerialPortType::Unknown => "unknown".into(),
            };
            serde_json::json!({ "port": p.port_name, "type": kind })
        })
        .collect();
    if args.json {
        writeln!(out, "{}", serde_json::json!({ "ports": rows }))?;
    } else if rows.is_empty() {
        writeln!(out, "no serial ports found")?;
    } else {
        for r in &rows {
            writeln!(
                out,
                "{}\t{}",
                r["port"].as_str().unwrap_or(""),
                r["type"].as_str().unwrap_or("")
            )?;
        }
    }
    Ok(())
}
