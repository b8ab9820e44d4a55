"""Rerun: the recorder, its rows and layout, the viewer process, reading recordings back. The only
package that imports rerun."""
