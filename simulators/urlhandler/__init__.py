"""pyserial URL handlers of the simulators (``rtisim://``)."""
