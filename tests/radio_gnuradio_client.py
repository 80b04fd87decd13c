"""Reads N samples from an rtl_tcp server through GNU Radio's osmosdr source and writes them as cf32.

Usage: radio_gnuradio_client.py PORT N OUT.cf32  (run with Debian's /usr/bin/python3)
"""
import sys

import osmosdr
from gnuradio import blocks, gr


def main():
    port, count, out = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
    tb = gr.top_block()
    src = osmosdr.source(args=f"numchan=1 rtl_tcp=127.0.0.1:{port}")
    src.set_sample_rate(250e3)
    src.set_center_freq(432.7e6)
    src.set_gain_mode(False)
    src.set_gain(20)
    head = blocks.head(gr.sizeof_gr_complex, count)
    sink = blocks.file_sink(gr.sizeof_gr_complex, out)
    tb.connect(src, head, sink)
    tb.run()


if __name__ == "__main__":
    main()
