# Debian's headless Chromium and its driver, for the browser tests (report, front panel).
# Installed when missing; CI runs as root on a Debian machine.
CHROMIUM := /usr/bin/chromium

browser: $(CHROMIUM)

$(CHROMIUM):
	apt-get update -qq
	DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver

.PHONY: browser
