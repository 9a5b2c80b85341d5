"""The live view (issue 17): flight (the state the page draws), sources (LCM and logs), server
(HTTP and Server-Sent Events; the `live_view` command), page/ (the browser side) and screenshot
(headless Chromium; the `page_screenshot` command). docs/live_view.md."""
