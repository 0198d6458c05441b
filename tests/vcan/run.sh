#!/usr/bin/env bash
# The CAN tests on a real Linux kernel with vcan.
#
#   tests/vcan/run.sh                 build the `vcan_*` test binaries and run them with vcan0/vcan1
#   tests/vcan/run.sh [--] CMD ARGS   run CMD with vcan0/vcan1 (repo root as working directory)
#
# Exits with the tests' (or CMD's) status. Where the host kernel has AF_CAN and vcan0 exists (or
# can be created: root and the vcan module), everything runs natively. Otherwise (the build and CI
# machines) the script boots a stock Debian kernel in qemu: everything comes from Debian packages
# it downloads itself with `apt-get download` and unpacks with `dpkg-deb -x` into target/vcan-vm/
# (kept while complete, rebuilt when this script, tests/vcan/init or the package versions change);
# nothing is installed on the system. The guest sees the host's / read-only (with a tmpfs overlay),
# so host-built binaries run unchanged. Facts behind the choices: ../shared/notes/vcan-vm.md.
#
# Environment:
#   RIG_VCAN_MODE=auto|vm|native   auto (default): native where the kernel has vcan, else the VM
#   RIG_VCAN_TIMEOUT=SECONDS       wall-clock limit of one VM run (default 900)
#   RIG_VCAN_MEM=MIB               guest memory (default 1024)
#   RIG_VCAN_VERBOSE=1             show the guest's kernel console on stderr after the run
# The command runs with RIG_VCAN=1 (tests that need vcan0 only run when it is set), RIG_VCAN_IFACES
# ("vcan0 vcan1"), RUST_BACKTRACE=1, can-utils (candump) on PATH and PYTHONPATH with Python
# cantools, the independent decoder of captures (pip-installed once into target/vcan-py; the
# host's python3 runs it, in the VM too).
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
repo=$(cd "$here/../.." && pwd)
mode=${RIG_VCAN_MODE:-auto}
timeout_s=${RIG_VCAN_TIMEOUT:-900}
mem_mib=${RIG_VCAN_MEM:-1024}
ifaces="vcan0 vcan1"

say() { echo "vcan: $*" >&2; }
die() {
    echo "vcan: error: $*" >&2
    exit 2
}
now() { date +%s.%N; }
elapsed() { awk -v a="$1" -v b="$(now)" 'BEGIN { printf "%.1f", b - a }'; }

# ---------------------------------------------------------------------------------------------
# Native: the host kernel has AF_CAN.

native_ready() {
    local ifc
    for ifc in $ifaces; do
        ip -details link show dev "$ifc" 2>/dev/null | grep -qw vcan || return 1
    done
}

# Creates the missing vcan interfaces when this is possible (root, vcan module); true when
# all of them exist afterwards.
native_setup() {
    command -v ip >/dev/null || return 1
    native_ready && return 0
    [ "$(id -u)" = 0 ] || return 1
    local ifc
    for ifc in $ifaces; do
        if ! ip link show dev "$ifc" >/dev/null 2>&1; then
            ip link add dev "$ifc" type vcan 2>/dev/null || return 1
            ip link set dev "$ifc" txqueuelen 10000 up || return 1
            say "created $ifc"
        fi
    done
    if [ "$(cat /proc/sys/net/core/rmem_max)" -lt 16777216 ]; then
        echo 16777216 >/proc/sys/net/core/rmem_max
    fi
    native_ready
}

run_native() {
    command -v candump >/dev/null || die "no candump on PATH: install can-utils"
    (cd "$repo" && RIG_VCAN=1 RIG_VCAN_IFACES="$ifaces" RUST_BACKTRACE=1 \
        PYTHONPATH="$py${PYTHONPATH:+:$PYTHONPATH}" "$@")
}

# ---------------------------------------------------------------------------------------------
# Python cantools, the capture's independent decoder: PyPI's, with its dependencies, into a
# private folder (nothing installed on the system; Debian bookworm has no python3-cantools).

py=$repo/target/vcan-py
cantools_req="cantools==45.1.0"

prepare_python() {
    local t0
    command -v python3 >/dev/null || die "no python3 (needed to decode the CAN capture with cantools)"
    if [ -f "$py/complete" ] && [ "$(cat "$py/complete")" = "$cantools_req" ]; then
        return 0
    fi
    t0=$(now)
    rm -rf "$py"
    mkdir -p "$py"
    python3 -m pip install --quiet --disable-pip-version-check --target "$py" \
        "$cantools_req" >"$repo/target/vcan-py.log" 2>&1 ||
        die "pip install $cantools_req into target/vcan-py failed:
$(cat "$repo/target/vcan-py.log")"
    PYTHONPATH=$py python3 -c 'import cantools' ||
        die "cantools installed into $py does not import"
    echo "$cantools_req" >"$py/complete"
    echo "vcan-timing: cantools $(elapsed "$t0") s" >&2
}

# ---------------------------------------------------------------------------------------------
# The VM: download, unpack, initramfs, boot.

vm=$repo/target/vcan-vm
root=$vm/root
stamp=$vm/complete

# Packages named here are downloaded even when installed on the host; their library
# dependencies only when missing on the host (apt's simulation lists what it would install).
named_pkgs="qemu-system-x86 qemu-system-common qemu-system-data seabios ipxe-qemu busybox-static kmod can-utils"
guest_modules="can can_raw vcan 9p 9pnet_virtio virtio_pci virtio_console overlay"

apt_ready() {
    apt-cache policy qemu-system-x86 2>/dev/null | grep -q 'Candidate: [0-9]'
}

kernel_pkg() {
    apt-cache depends linux-image-amd64 2>/dev/null |
        awk '$1 == "Depends:" && $2 ~ /^linux-image-[0-9]/ { print $2; exit }'
}

package_list() {
    local sim
    sim=$(apt-get install -s --no-install-recommends $named_pkgs 2>&1) ||
        die "apt-get cannot resolve the dependencies of: $named_pkgs
$sim"
    {
        printf '%s\n' $named_pkgs
        awk '$1 == "Inst" { print $2 }' <<<"$sim"
        kernel_pkg
    } | sort -u
}

fetch() {
    local t0 pkgs=("$@") p
    t0=$(now)
    mkdir -p "$vm/debs"
    say "downloading ${#pkgs[@]} Debian packages into target/vcan-vm/debs"
    if ! (cd "$vm/debs" && apt-get download -q=2 -o APT::Sandbox::User=root "${pkgs[@]}") >"$vm/apt.log" 2>&1 &&
        [ "$(id -u)" = 0 ]; then
        say "download failed; package lists may be stale: apt-get update and once more"
        apt-get update -q=2 || die "apt-get update failed"
    fi
    if ! (cd "$vm/debs" && apt-get download -q=2 -o APT::Sandbox::User=root "${pkgs[@]}") >"$vm/apt.log" 2>&1; then
        # Once more one by one, to name the package that fails.
        for p in "${pkgs[@]}"; do
            (cd "$vm/debs" && apt-get download -q=2 -o APT::Sandbox::User=root "$p") >"$vm/apt.log" 2>&1 ||
                die "download of Debian package '$p' failed (apt-get download $p):
$(cat "$vm/apt.log")"
        done
    fi
    say "$(du -sm "$vm/debs" | cut -f1) MB downloaded"
    echo "vcan-timing: download $(elapsed "$t0") s" >&2
}

unpack() {
    local d
    mkdir -p "$root"
    for d in "$vm"/debs/*.deb; do
        dpkg-deb -x "$d" "$root" || die "dpkg-deb -x $d failed"
    done
}

# The bzImage's payload (xz, zstd, lzma, gzip or lz4): qemu boots the uncompressed ELF directly
# (PVH), which saves the kernel's own decompression (seconds under TCG).
extract_vmlinux() {
    local bz=$1 out=$2 sig tool off
    for sig in '\xfd7zXZ\x00:xz -dc' '\x28\xb5\x2f\xfd:zstd -dcq' '\x1f\x8b\x08:gzip -dc' \
        '\x5d\x00\x00\x00:xz -dc --format=lzma' '\x02\x21\x4c\x18:lz4 -dc'; do
        tool=${sig#*:}
        command -v "${tool%% *}" >/dev/null || continue
        for off in $(LC_ALL=C grep -obUaP "${sig%%:*}" "$bz" | cut -d: -f1 | head -5); do
            tail -c +"$((off + 1))" "$bz" | $tool >"$out" 2>/dev/null || true
            if [ "$(head -c 4 "$out" | od -An -tx1 | tr -d ' ')" = 7f454c46 ]; then
                return 0
            fi
        done
    done
    rm -f "$out"
    return 1
}

build_initramfs() {
    local kver=$1 t0 ir mods line m
    t0=$(now)
    ir=$(mktemp -d "$vm/initramfs.XXXXXX")
    mkdir -p "$ir/bin" "$vm/tools"
    cp "$root/bin/busybox" "$ir/bin/busybox" || die "no static busybox in busybox-static"
    cp "$here/init" "$ir/init"
    chmod 755 "$ir/init" "$ir/bin/busybox"

    # kmod's tools are one binary dispatched on its name.
    ln -sf "$root/bin/kmod" "$vm/tools/depmod"
    ln -sf "$root/bin/kmod" "$vm/tools/modprobe"
    "$vm/tools/depmod" -b "$root" "$kver" || die "depmod on the unpacked modules of $kver failed"
    : >"$ir/modules.load"
    for m in $guest_modules; do
        mods=$("$vm/tools/modprobe" -d "$root" -S "$kver" --show-depends "$m" 2>&1) ||
            die "kernel module '$m' is missing from linux-image $kver: $mods"
        while read -r line; do
            case "$line" in
            insmod\ *)
                line=${line#insmod }
                line=${line%% *}
                line=${line#"$root"}
                if ! grep -qxF "$line" "$ir/modules.load"; then
                    mkdir -p "$ir$(dirname "$line")"
                    case "$line" in
                    *.ko.xz) xz -dc "$root$line" >"$ir${line%.xz}" && line=${line%.xz} ;;
                    *.ko.zst) zstd -dcq "$root$line" >"$ir${line%.zst}" && line=${line%.zst} ;;
                    *) cp "$root$line" "$ir$line" ;;
                    esac
                    echo "$line" >>"$ir/modules.load"
                fi
                ;;
            builtin\ *) ;;
            *) die "unexpected modprobe output for '$m': $line" ;;
            esac
        done <<<"$mods"
    done
    (cd "$ir" && find . | LC_ALL=C sort | "$root/bin/busybox" cpio -o -H newc 2>/dev/null) >"$vm/initramfs.cpio" ||
        die "writing the initramfs failed"
    say "initramfs: $(wc -l <"$ir/modules.load") modules, $(du -k "$vm/initramfs.cpio" | cut -f1) kB"
    rm -rf "$ir"
    echo "vcan-timing: initramfs $(elapsed "$t0") s" >&2
}

prepare_vm() {
    local pkgs key kver vmlinuz t0
    command -v apt-get >/dev/null && command -v dpkg-deb >/dev/null ||
        die "the VM needs apt-get and dpkg-deb (a Debian or Ubuntu host)"
    key=$(cat "$here/run.sh" "$here/init" | sha256sum | cut -d' ' -f1)
    if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$key" ]; then
        return 0
    fi
    # Downloads are kept once complete (rm -rf target/vcan-vm to take newer Debian packages);
    # everything else is rebuilt when this script or the init changes.
    if [ -f "$vm/debs/complete" ]; then
        find "$vm" -mindepth 1 -maxdepth 1 ! -name debs -exec rm -rf {} +
    else
        rm -rf "$vm"
        mkdir -p "$vm"
        if ! apt_ready; then
            [ "$(id -u)" = 0 ] || die "apt has no package lists (run apt-get update as root)"
            say "apt has no package lists: apt-get update"
            apt-get update -q=2 || die "apt-get update failed"
        fi
        mapfile -t pkgs < <(package_list)
        [ "${#pkgs[@]}" -gt 1 ] || die "could not list the packages to download"
        grep -q '^linux-image-[0-9]' < <(printf '%s\n' "${pkgs[@]}") ||
            die "apt-cache does not name the kernel package of linux-image-amd64"
        fetch "${pkgs[@]}"
        printf '%s\n' "${pkgs[@]}" >"$vm/debs/complete"
    fi
    t0=$(now)
    unpack
    kver=$(basename "$(ls -d "$root"/lib/modules/*/ | head -1)")
    vmlinuz=$root/boot/vmlinuz-$kver
    [ -f "$vmlinuz" ] || die "no kernel image $vmlinuz in the unpacked linux-image package"
    extract_vmlinux "$vmlinuz" "$vm/vmlinux" ||
        die "could not extract the uncompressed kernel from $vmlinuz (need xz or zstd)"
    echo "vcan-timing: unpack $(elapsed "$t0") s (dpkg-deb -x, vmlinux)" >&2
    build_initramfs "$kver"
    echo "$kver" >"$vm/kernel-version"
    echo "$key" >"$stamp"
}

host_tsc_khz() {
    local khz
    if [ -r /sys/devices/system/cpu/cpu0/tsc_freq_khz ]; then
        cat /sys/devices/system/cpu/cpu0/tsc_freq_khz
        return
    fi
    khz=$( (dmesg 2>/dev/null || journalctl -k -b 2>/dev/null || true) |
        sed -n 's/.*tsc: \(Refined TSC clocksource calibration\|Detected\): \([0-9.]*\) MHz.*/\2/p' | tail -1)
    [ -n "$khz" ] || khz=$(awk -F: '/^cpu MHz/ { print $2; exit }' /proc/cpuinfo)
    awk -v m="$khz" 'BEGIN { printf "%d\n", m * 1000 }'
}

# Runs "$@" in the VM; returns its exit status.
run_vm() {
    local run qemu rc t0 pid_out pid_err status khz v
    qemu=$root/usr/bin/qemu-system-x86_64
    [ -x "$qemu" ] || die "no qemu-system-x86_64 in $root"
    run=$(mktemp -d "$vm/run.XXXXXX")
    # shellcheck disable=SC2064
    trap "rm -rf '$run'" EXIT

    {
        echo "cd $(printf '%q' "$repo") || exit 125"
        echo "export PATH=$(printf '%q' "$root/usr/bin:$PATH")"
        echo "export RIG_VCAN=1 RIG_VCAN_IFACES=$(printf '%q' "$ifaces") RUST_BACKTRACE=\${RUST_BACKTRACE:-1}"
        echo "export PYTHONPATH=$(printf '%q' "$py${PYTHONPATH:+:$PYTHONPATH}")"
        for v in HOME USER LANG TERM CARGO_HOME RUSTUP_HOME RUST_LOG RUST_BACKTRACE CARGO_TARGET_DIR; do
            [ -n "${!v:-}" ] && echo "export $v=$(printf '%q' "${!v}")"
        done
        compgen -e | grep '^RIG_' | grep -v '^RIG_VCAN' | while read -r v; do
            echo "export $v=$(printf '%q' "${!v}")"
        done
        printf 'exec'
        printf ' %q' "$@"
        echo
    } >"$run/cmd.sh"

    mkfifo "$run/stdout" "$run/stderr"
    # Hold a writer on each fifo so the readers never block on open and end when it closes.
    exec {fo}<>"$run/stdout" {fe}<>"$run/stderr"
    cat "$run/stdout" {fo}>&- {fe}>&- &
    pid_out=$!
    cat "$run/stderr" >&2 {fo}>&- {fe}>&- &
    pid_err=$!

    khz=$(host_tsc_khz)
    t0=$(now)
    rc=0
    LD_LIBRARY_PATH=$root/usr/lib/x86_64-linux-gnu:$root/lib/x86_64-linux-gnu${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH} \
        timeout --kill-after=10 "$timeout_s" "$qemu" \
        -L "$root/usr/share/qemu" -L "$root/usr/share/seabios" \
        -nodefaults -no-user-config -nographic -monitor none -serial "file:$run/console.log" \
        -machine pc -accel tcg -cpu max -smp 1 -m "$mem_mib" -no-reboot \
        -kernel "$vm/vmlinux" -initrd "$vm/initramfs.cpio" \
        -append "console=ttyS0 acpi=off quiet loglevel=3 mitigations=off panic=-1 tsc_early_khz=$khz tsc=reliable rdinit=/init" \
        -virtfs "local,path=/,mount_tag=hostroot,security_model=none,readonly=on,multidevs=remap" \
        -virtfs "local,path=$run,mount_tag=results,security_model=none,multidevs=remap" \
        -device virtio-serial-pci \
        -chardev "file,id=gout,path=$run/stdout" -device virtserialport,chardev=gout,name=rig.stdout \
        -chardev "file,id=gerr,path=$run/stderr" -device virtserialport,chardev=gerr,name=rig.stderr \
        </dev/null {fo}>&- {fe}>&- || rc=$?
    exec {fo}>&- {fe}>&-
    wait "$pid_out" "$pid_err" || true
    echo "vcan-timing: vm $(elapsed "$t0") s (boot, command, power-off)" >&2

    if [ "${RIG_VCAN_VERBOSE:-0}" = 1 ]; then
        sed 's/^/vcan console: /' "$run/console.log" >&2 || true
    fi
    if [ -f "$run/status" ]; then
        status=$(cat "$run/status")
        return "$status"
    fi
    if [ "$rc" = 124 ] || [ "$rc" = 137 ]; then
        say "the VM did not finish within $timeout_s s (RIG_VCAN_TIMEOUT)"
    elif [ -f "$run/status.err" ]; then
        say "the VM's init failed: $(cat "$run/status.err")"
    else
        say "the VM ended without an exit status (qemu exit $rc)"
    fi
    say "last lines of the guest console:"
    tail -n 30 "$run/console.log" >&2 || true
    return 125
}

# ---------------------------------------------------------------------------------------------
# The default suite: the `vcan_*` integration tests.

vcan_test_binaries() {
    (cd "$repo" && cargo test --workspace --locked --no-run --message-format=json) |
        grep '"reason":"compiler-artifact"' | grep '"kind":\["test"\]' |
        grep '"target":{[^}]*"name":"vcan_' |
        sed -n 's/.*"executable":"\([^"]*\)".*/\1/p'
}

# Runs each binary (inside the VM or natively) and prints one line per binary.
run_binaries() {
    local exe failed=0 t0
    for exe in "$@"; do
        t0=$(now)
        if "$exe" --test-threads=1 --nocapture; then
            echo "vcan: PASS $(basename "$exe") ($(elapsed "$t0") s)" >&2
        else
            echo "vcan: FAIL $(basename "$exe") ($(elapsed "$t0") s)" >&2
            failed=1
        fi
    done
    return "$failed"
}

main() {
    local cmd=() t0 exes native=0
    t0=$(now)
    if [ "${1:-}" = --run-binaries ]; then
        shift
        run_binaries "$@"
        return
    fi
    [ "${1:-}" = -- ] && shift
    case "$mode" in
    auto) native_setup && native=1 ;;
    native) native_setup || die "RIG_VCAN_MODE=native but $ifaces cannot be made ready on this kernel" ;;
    vm) ;;
    *) die "RIG_VCAN_MODE must be auto, vm or native (not '$mode')" ;;
    esac
    [ "$mode" = native ] && native=1

    if [ "$#" -gt 0 ]; then
        cmd=("$@")
    else
        local tb
        tb=$(now)
        mapfile -t exes < <(vcan_test_binaries)
        [ "${#exes[@]}" -gt 0 ] || die "no test binaries named vcan_* (cargo test --no-run found none)"
        echo "vcan-timing: build $(elapsed "$tb") s (${#exes[@]} test binaries)" >&2
        cmd=(bash "$here/run.sh" --run-binaries "${exes[@]}")
    fi

    prepare_python
    local rc=0
    if [ "$native" = 1 ]; then
        say "the host kernel has vcan: running natively"
        run_native "${cmd[@]}" || rc=$?
    else
        say "no vcan on this kernel: running in a qemu VM (Debian kernel, TCG)"
        prepare_vm
        run_vm "${cmd[@]}" || rc=$?
    fi
    echo "vcan-timing: total $(elapsed "$t0") s, exit $rc" >&2
    return "$rc"
}

main "$@"
